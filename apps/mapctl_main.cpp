// helimap-mapctl: queries, exports and pictures of a saved map.
#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/map_query.hpp"
#include "helimap/core/planner.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/interchange/interchange.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/live/live.hpp"
#include "helimap/render/image.hpp"
#include "helimap/runtime/component.hpp"
#include "mapctl.hpp"

#include <cstring>
#include <optional>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

using namespace helimap;
using helimap_mapctl::Args;

namespace {

const char* kUsageHead =
    "usage: helimap-mapctl COMMAND [ARGS] [--json]\n\nCommands (MAP is a saved map: vehicleN.hmap or shared.hmap; NED "
    "metres):\n";
const char* kUsageTail =
    "Live: at, box, ray, clearance and plan take --live instead of MAP and ask a running system over DDS\n"
    "(--map N: 0 the shared map (the merger), N vehicle N's local window (its local mapper);\n"
    "--timeout-ms T, default 3000). Set CYCLONEDDS_URI, and HELIMAP_DOMAIN as the mission's.\n"
    "Options: --json prints one JSON object instead of text.\n"
    "Exit: 0 ok, 1 no result (no path / no obstacle) or an unreadable file, 2 bad arguments.\n";

[[noreturn]] void usageError(const std::string& msg) {
  std::cerr << "helimap-mapctl: " << msg << " (see --help)\n";
  std::exit(2);
}

double number(const std::string& s, const char* what) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || !std::isfinite(v))
    usageError(std::string(what) + " expects a number, got '" + s + "'");
  return v;
}

core::Vec3 vec(const Args& a, size_t i, const char* what) {
  if (a.pos.size() < i + 3) usageError(std::string(what) + " needs three numbers");
  return {number(a.pos[i], what), number(a.pos[i + 1], what), number(a.pos[i + 2], what)};
}

double optNum(const Args& a, const std::string& k, double def) {
  auto it = a.opt.find(k);
  return it == a.opt.end() ? def : number(it->second, k.c_str());
}

core::KdTree load(const std::string& path) {
  try {
    return io::loadAnyMap(path);
  } catch (const std::exception& e) {
    std::cerr << "helimap-mapctl: cannot load the map: " << e.what() << "\n";
    std::exit(1);
  }
}

std::string boxJson(const core::Box& b) {
  char s[200];
  std::snprintf(s, sizeof s, "[[%.3f,%.3f,%.3f],[%.3f,%.3f,%.3f]]", b.lo.x(), b.lo.y(), b.lo.z(), b.hi.x(), b.hi.y(),
                b.hi.z());
  return s;
}
std::string boxText(const core::Box& b) {
  char s[200];
  std::snprintf(s, sizeof s, "(%.2f, %.2f, %.2f) .. (%.2f, %.2f, %.2f)", b.lo.x(), b.lo.y(), b.lo.z(), b.hi.x(),
                b.hi.y(), b.hi.z());
  return s;
}
const char* cls(int32_t v) {
  return v > 0 ? "occupied" : (v < 0 ? "free" : "unknown");
}

render::RenderOptions renderOptions(const Args& a, const core::KdTree& t, core::World& world, bool& have_world) {
  render::RenderOptions o;
  // the occupied/free extent, with a margin
  core::Box ext{core::Vec3::Constant(1e9), core::Vec3::Constant(-1e9)};
  t.forEachLeaf([&](const core::Leaf& l) {
    if (l.value == 0 || l.box.size().maxCoeff() > 64) return;
    ext.lo = ext.lo.cwiseMin(l.box.lo);
    ext.hi = ext.hi.cwiseMax(l.box.hi);
  });
  if (!ext.valid()) ext = {core::Vec3(-20, -20, -10), core::Vec3(20, 20, 1)};
  o.region = {ext.lo - core::Vec3(5, 5, 0), ext.hi + core::Vec3(5, 5, 0)};
  o.region.lo.z() = optNum(a, "--z-min", -1000);
  o.region.hi.z() = optNum(a, "--z-max", 1000);
  o.px_per_m = optNum(a, "--px-per-m", 5);
  if (o.px_per_m <= 0 || o.region.size().x() * o.px_per_m > 8000 || o.region.size().y() * o.px_per_m > 8000)
    usageError("--px-per-m gives a picture larger than 8000 px");
  if (a.opt.count("--title")) o.title = a.opt.at("--title");
  if (a.opt.count("--world")) {
    world = config::loadWorld(a.opt.at("--world"));
    have_world = true;
    o.world = &world;
  }
  if (a.opt.count("--flights")) {
    static const render::Rgb colors[] = {{230, 30, 120}, {255, 120, 0}, {0, 160, 160}, {120, 60, 200}};
    std::stringstream ss(a.opt.at("--flights"));
    int k = 0;
    for (std::string f; std::getline(ss, f, ',');) {
      const auto fp = config::loadFlightPlan(f);
      const auto traj = core::simulateFlight(fp.plan, 10);
      render::Path p;
      p.label = "flight " + std::to_string(k + 1);
      p.color = colors[k % 4];
      for (const auto& s : traj) p.points.push_back(s.pose.position);
      o.paths.push_back(p);
      ++k;
    }
  }
  return o;
}

int cmdInfo(const Args& a) {
  if (a.pos.size() != 1) usageError("info MAP");
  const auto t = load(a.pos[0]);
  size_t occ = 0, fr = 0, unk = 0;
  core::Box ext{core::Vec3::Constant(1e9), core::Vec3::Constant(-1e9)};
  t.forEachLeaf([&](const core::Leaf& l) {
    (l.value > 0 ? occ : l.value < 0 ? fr : unk)++;
    if (l.value != 0) {
      ext.lo = ext.lo.cwiseMin(l.box.lo);
      ext.hi = ext.hi.cwiseMax(l.box.hi);
    }
  });
  std::string contrib;
  auto bytes = io::readFile(a.pos[0]);
  if (bytes && bytes->size() > 8 && std::memcmp(bytes->data(), "HELIMAPS", 8) == 0) {
    core::KdTreeOptions o;
    const auto d = core::decodeShared(*bytes, o);
    for (const auto& [v, c] : d.map.contributions())
      contrib += (contrib.empty() ? "" : ",") + std::string("{\"vehicle\":") + std::to_string(v) +
                 ",\"deltas\":" + std::to_string(c.deltas) + ",\"leaves\":" + std::to_string(c.leaves) + "}";
  }
  if (a.json) {
    std::cout << "{\"file\":\"" << a.pos[0] << "\",\"root\":" << boxJson(t.rootBox())
              << ",\"known_extent\":" << (ext.valid() ? boxJson(ext) : "null") << ",\"leaves\":" << t.leafCount()
              << ",\"nodes\":" << t.nodeCount() << ",\"occupied_leaves\":" << occ << ",\"free_leaves\":" << fr
              << ",\"unknown_leaves\":" << unk << ",\"memory_bytes\":" << t.memoryBytes()
              << ",\"min_cell_m\":" << t.options().min_cell_size_m << ",\"depth\":" << t.depth()
              << ",\"contributions\":[" << contrib << "]}\n";
  } else {
    std::cout << a.pos[0] << "\n  root box     " << boxText(t.rootBox()) << "\n  known extent "
              << (ext.valid() ? boxText(ext) : "(empty)") << "\n  leaves       " << t.leafCount() << " (" << occ
              << " occupied, " << fr << " free, " << unk << " unknown)\n  nodes        " << t.nodeCount() << ", depth "
              << t.depth() << "\n  memory       " << t.memoryBytes() << " bytes\n  min cell     "
              << t.options().min_cell_size_m << " m\n";
    if (!contrib.empty()) std::cout << "  contributions " << contrib << "\n";
  }
  return 0;
}

// at / box / ray / clearance: on a saved map (MAP first), or with --live on a
// running system's map (--map N: 0 the shared map, N vehicle N's local window).
struct Target {
  bool live = false;
  uint32_t map_id = 0;
  size_t first = 0;  // index of the first number in a.pos
  std::optional<core::KdTree> tree;
};

Target target(const Args& a, size_t numbers, const char* synopsis) {
  Target t;
  t.live = a.opt.count("--live") > 0;
  if (t.live) {
    if (a.pos.size() != numbers) usageError(std::string(synopsis) + " (with --live: no MAP)");
    const double m = optNum(a, "--map", 0);
    if (m < 0 || m > 1e6 || m != std::floor(m)) usageError("--map expects a map id (0: shared, N: vehicle N's window)");
    t.map_id = static_cast<uint32_t>(m);
  } else {
    if (a.pos.size() != numbers + 1) usageError(synopsis);
    t.first = 1;
    t.tree = load(a.pos[0]);
  }
  return t;
}

struct Answered {
  core::QueryAnswer a;
  uint64_t version = 0;
  double latency_ms = -1;
};

Answered run(const Args& args, const Target& t, const core::QueryRequest& r) {
  Answered out;
  if (!t.live) {
    out.a = core::answer(*t.tree, r);
    return out;
  }
  dds::Participant p =
      dds::processParticipant(static_cast<dds_domainid_t>(runtime::envDomain() < 0 ? 0 : runtime::envDomain()), 0);
  live::QueryClient c(p);
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(optNum(args, "--timeout-ms", 3000)));
  c.waitForServer(timeout);
  const auto res = c.call(t.map_id, r, timeout);
  out.a = res.answer;
  out.version = res.map_version;
  out.latency_ms = std::chrono::duration<double, std::milli>(res.latency).count();
  return out;
}

// An error reply or a timeout: exit 1 (no result) or 2 (the request was refused as bad).
int reportError(const Args& a, const Answered& r) {
  if (r.a.error == core::QueryError::kOk) return -1;
  if (a.json)
    std::cout << "{\"error\":" << static_cast<int>(r.a.error) << ",\"error_text\":\"" << r.a.error_text << "\"}\n";
  else
    std::cerr << "helimap-mapctl: " << r.a.error_text << "\n";
  return r.a.error == core::QueryError::kBadRequest ? 2 : 1;
}

std::string liveJson(const Answered& r) {
  if (r.latency_ms < 0) return "";
  char s[96];
  std::snprintf(s, sizeof s, ",\"map_version\":%llu,\"latency_ms\":%.3f", static_cast<unsigned long long>(r.version),
                r.latency_ms);
  return s;
}

int cmdAt(const Args& a) {
  const auto t = target(a, 3, "at MAP X Y Z");
  core::QueryRequest q;
  q.kind = core::QueryKind::kPoint;
  q.point = vec(a, t.first, "at");
  const auto r = run(a, t, q);
  if (int e = reportError(a, r); e >= 0) return e;
  const auto& p = q.point;
  if (a.json)
    std::cout << "{\"point\":[" << p.x() << "," << p.y() << "," << p.z()
              << "],\"value\":" << (r.a.found ? std::to_string(r.a.value) : "null") << ",\"class\":\""
              << (r.a.found ? cls(r.a.value) : "outside") << "\",\"leaf\":" << (r.a.found ? boxJson(r.a.cell) : "null")
              << liveJson(r) << "}\n";
  else if (r.a.found)
    std::cout << cls(r.a.value) << " (value " << r.a.value << ") in " << (t.live && t.map_id ? "cell " : "leaf ")
              << boxText(r.a.cell) << "\n";
  else
    std::cout << "outside the map\n";
  return r.a.found ? 0 : 1;
}

int cmdBox(const Args& a) {
  const auto t = target(a, 6, "box MAP X0 Y0 Z0 X1 Y1 Z1");
  core::QueryRequest q;
  q.kind = core::QueryKind::kBox;
  q.point = vec(a, t.first, "box");
  q.point2 = vec(a, t.first + 3, "box");
  const auto r = run(a, t, q);
  if (int e = reportError(a, r); e >= 0) return e;
  if (a.json)
    std::cout << "{\"occupied\":" << r.a.occupied << ",\"free\":" << r.a.free << ",\"unknown\":" << r.a.unknown
              << ",\"occupied_volume_m3\":" << r.a.occupied_volume_m3 << liveJson(r) << "}\n";
  else
    std::cout << (t.live && t.map_id ? "cells" : "leaves") << " in the box: " << r.a.occupied << " occupied ("
              << r.a.occupied_volume_m3 << " m^3), " << r.a.free << " free, " << r.a.unknown << " unknown\n";
  return 0;
}

int cmdRay(const Args& a) {
  const auto t = target(a, 6, "ray MAP X Y Z DX DY DZ");
  core::QueryRequest q;
  q.kind = core::QueryKind::kRay;
  q.point = vec(a, t.first, "ray");
  q.point2 = vec(a, t.first + 3, "ray");
  q.range_m = optNum(a, "--max-range", 100);
  const auto r = run(a, t, q);
  if (int e = reportError(a, r); e >= 0) return e;
  if (a.json)
    std::cout << "{\"hit\":" << (r.a.found ? "true" : "false")
              << ",\"distance_m\":" << (r.a.found ? std::to_string(r.a.distance_m) : "null")
              << ",\"leaf\":" << (r.a.found ? boxJson(r.a.cell) : "null")
              << ",\"value\":" << (r.a.found ? std::to_string(r.a.value) : "null") << liveJson(r) << "}\n";
  else if (r.a.found)
    std::cout << "obstacle at " << r.a.distance_m << " m: " << boxText(r.a.cell) << " (value " << r.a.value << ")\n";
  else
    std::cout << "no obstacle within " << q.range_m << " m\n";
  return r.a.found ? 0 : 1;
}

int cmdClearance(const Args& a) {
  const auto t = target(a, 3, "clearance MAP X Y Z");
  core::QueryRequest q;
  q.kind = core::QueryKind::kClearance;
  q.point = vec(a, t.first, "clearance");
  q.range_m = optNum(a, "--radius", 20);
  const auto r = run(a, t, q);
  if (int e = reportError(a, r); e >= 0) return e;
  if (a.json)
    std::cout << "{\"clearance_m\":" << (r.a.found ? std::to_string(r.a.distance_m) : "null")
              << ",\"radius_m\":" << q.range_m << liveJson(r) << "}\n";
  else if (r.a.found)
    std::cout << "nearest obstacle " << r.a.distance_m << " m away\n";
  else
    std::cout << "no obstacle within " << q.range_m << " m\n";
  return r.a.found ? 0 : 1;
}

// Query latency of a running system: N requests of each kind, percentiles.
int cmdQueryBench(const Args& a) {
  if (!a.opt.count("--live")) usageError("query-bench needs --live");
  if (a.pos.size() != 3) usageError("query-bench --live [--map N] X Y Z [--count N]");
  const auto t = target(a, 3, "query-bench --live X Y Z");
  const auto p0 = vec(a, 0, "query-bench");
  const int n = static_cast<int>(optNum(a, "--count", 500));
  if (n < 1 || n > 1000000) usageError("--count expects 1..1000000");
  dds::Participant p =
      dds::processParticipant(static_cast<dds_domainid_t>(runtime::envDomain() < 0 ? 0 : runtime::envDomain()), 0);
  live::QueryClient c(p);
  if (!c.waitForServer(std::chrono::seconds(5))) {
    std::cerr << "helimap-mapctl: no query server matched in 5 s\n";
    return 1;
  }
  std::cout << "{\"map_id\":" << t.map_id << ",\"count\":" << n << ",\"kinds\":[";
  bool first = true, bad = false;
  for (auto kind :
       {core::QueryKind::kPoint, core::QueryKind::kRay, core::QueryKind::kClearance, core::QueryKind::kBox}) {
    std::vector<double> ms;
    size_t errors = 0, timeouts = 0;
    for (int i = 0; i < n; ++i) {
      core::QueryRequest q;
      q.kind = kind;
      q.point = p0 + core::Vec3(0.1 * (i % 10), 0.1 * (i % 7), 0);
      q.point2 = kind == core::QueryKind::kBox ? q.point + core::Vec3(4, 4, 2) : core::Vec3(1, 0.1 * (i % 5), 0);
      q.range_m = 15;
      const auto r = c.call(t.map_id, q, std::chrono::milliseconds(1000));
      if (r.timed_out)
        ++timeouts;
      else if (r.answer.error != core::QueryError::kOk)
        ++errors;
      ms.push_back(std::chrono::duration<double, std::milli>(r.latency).count());
    }
    std::sort(ms.begin(), ms.end());
    auto at = [&](double q) { return ms[std::min(ms.size() - 1, static_cast<size_t>(q * (ms.size() - 1) + 0.5))]; };
    std::printf("%s{\"kind\":\"%s\",\"p50_ms\":%.3f,\"p99_ms\":%.3f,\"max_ms\":%.3f,\"errors\":%zu,\"timeouts\":%zu}",
                first ? "" : ",", core::toString(kind), at(0.5), at(0.99), ms.back(), errors, timeouts);
    first = false;
    bad = bad || timeouts > 0;
  }
  std::cout << "]}\n";
  return bad ? 1 : 0;
}

int cmdExport(const Args& a) {
  if (a.pos.size() != 2) usageError("export MAP (--csv|--ply|--ply-points|--bt) OUT");
  const auto t = load(a.pos[0]);
  if (a.opt.count("--csv"))
    io::writeMapCsvFile(t, a.pos[1], a.opt.count("--include-free") > 0);
  else if (a.opt.count("--ply"))
    interchange::writePly(t, a.pos[1], true);
  else if (a.opt.count("--ply-points"))
    interchange::writePly(t, a.pos[1], false);
  else if (a.opt.count("--bt"))
    interchange::writeBt(t, a.pos[1]);
  else
    usageError("export needs one of --csv, --ply, --ply-points, --bt");
  if (a.json)
    std::cout << "{\"wrote\":\"" << a.pos[1] << "\"}\n";
  else
    std::cout << "wrote " << a.pos[1] << "\n";
  return 0;
}

int cmdRender(const Args& a) {
  if (a.pos.size() != 2) usageError("render MAP OUT.png");
  const auto t = load(a.pos[0]);
  core::World w;
  bool hw = false;
  auto o = renderOptions(a, t, w, hw);
  if (o.title.empty()) o.title = a.pos[0].substr(a.pos[0].find_last_of('/') + 1);
  render::renderTopDown(t, o).write(a.pos[1]);
  if (a.json)
    std::cout << "{\"wrote\":\"" << a.pos[1] << "\"}\n";
  else
    std::cout << "wrote " << a.pos[1] << "\n";
  return 0;
}

int cmdDiff(const Args& a) {
  if (a.pos.size() != 2) usageError("diff A B");
  const auto ta = load(a.pos[0]), tb = load(a.pos[1]);
  core::World w;
  bool hw = false;
  auto o = renderOptions(a, tb, w, hw);
  o.title = "difference: " + a.pos[0] + " (A) to " + a.pos[1] + " (B)";
  render::DiffCounts c;
  const auto img = render::renderDiff(ta, tb, o, c);
  if (a.opt.count("--png")) img.write(a.opt.at("--png"));
  if (a.json)
    std::cout << "{\"occupied_only_in_a\":" << c.only_a_occupied << ",\"occupied_only_in_b\":" << c.only_b_occupied
              << ",\"other_changes\":" << c.other << ",\"unchanged\":" << c.same << "}\n";
  else
    std::cout << "pieces occupied only in A: " << c.only_a_occupied << ", only in B: " << c.only_b_occupied
              << ", other class changes: " << c.other << ", unchanged: " << c.same << "\n";
  return 0;
}

// A CSV (a header row, then numbers) as a line chart: --x names the x
// column, --y the y columns (comma separated, one panel each), --scale
// multiplies each y column (comma separated, e.g. 1e-6 for bytes -> MB).
int cmdChart(const Args& a) {
  if (a.pos.size() != 2) usageError("chart CSV OUT.png --x COL --y COL[,COL...]");
  if (!a.opt.count("--x") || !a.opt.count("--y")) usageError("chart needs --x and --y");
  std::ifstream in(a.pos[0]);
  if (!in) throw std::runtime_error(a.pos[0] + ": cannot open");
  auto split = [](std::string line, char sep = ',') {
    if (!line.empty() && line.back() == '\r') line.pop_back();  // a CRLF file
    std::vector<std::string> out;
    std::stringstream ss(line);
    std::string f;
    while (std::getline(ss, f, sep)) out.push_back(f);
    return out;
  };
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(a.pos[0] + ": empty");
  const auto head = split(line);
  auto column = [&](const std::string& name) {
    for (size_t i = 0; i < head.size(); ++i)
      if (head[i] == name) return i;
    throw std::runtime_error(a.pos[0] + ": no column '" + name + "'");
  };
  const size_t xc = column(a.opt.at("--x"));
  const auto ynames = split(a.opt.at("--y"));
  std::vector<double> scale(ynames.size(), 1.0);
  if (a.opt.count("--scale")) {
    const auto sc = split(a.opt.at("--scale"));
    for (size_t i = 0; i < sc.size() && i < scale.size(); ++i) scale[i] = std::stod(sc[i]);
  }
  std::vector<size_t> yc;
  for (const auto& n : ynames) yc.push_back(column(n));
  std::vector<double> x;
  std::vector<render::ChartSeries> series(ynames.size());
  static const render::Rgb kColours[] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {148, 103, 189}};
  for (size_t k = 0; k < ynames.size(); ++k) {
    char sc[48] = "";
    if (scale[k] != 1.0) std::snprintf(sc, sizeof sc, " (x %g)", scale[k]);
    series[k].label = ynames[k] + sc;
    if (a.opt.count("--labels")) {  // separated by ';' (a label may hold a comma)
      const auto labels = split(a.opt.at("--labels"), ';');
      if (k < labels.size()) series[k].label = labels[k];
    }
    series[k].color = kColours[k % 4];
  }
  size_t row = 1;
  while (std::getline(in, line)) {
    ++row;
    if (line.empty()) continue;
    const auto f = split(line);
    try {
      const double xv = std::stod(f.at(xc));
      if (!std::isfinite(xv)) throw std::invalid_argument("x");
      x.push_back(xv);
      for (size_t k = 0; k < yc.size(); ++k) series[k].y.push_back(std::stod(f.at(yc[k])) * scale[k]);
    } catch (const std::exception&) {
      throw std::runtime_error(a.pos[0] + ":" + std::to_string(row) + ": not a row of numbers");
    }
  }
  const std::string title = a.opt.count("--title") ? a.opt.at("--title") : a.pos[0];
  const std::string x_label = a.opt.count("--x-label") ? a.opt.at("--x-label") : a.opt.at("--x");
  render::renderChart(title, x_label, x, series).write(a.pos[1]);
  std::cout << "wrote " << a.pos[1] << " (" << x.size() << " rows, " << series.size() << " series)\n";
  return 0;
}

int cmdPlanLive(const Args& a) {
  const auto t = target(a, 6, "plan --live SX SY SZ GX GY GZ");
  core::QueryRequest q;
  q.kind = core::QueryKind::kPath;
  q.point = vec(a, 0, "plan");
  q.point2 = vec(a, 3, "plan");
  q.clearance_m = optNum(a, "--clearance", 1.0);
  if (a.opt.count("--unknown")) {
    const std::string u = a.opt.at("--unknown");
    if (u != "blocked" && u != "free") usageError("--unknown expects blocked or free");
    q.unknown_is_free = u == "free";
  }
  const auto r = run(a, t, q);
  if (int e = reportError(a, r); e >= 0) return e;
  if (a.json) {
    std::cout << "{\"found\":" << (r.a.found ? "true" : "false") << ",\"length_m\":" << r.a.distance_m
              << ",\"waypoints\":[";
    for (size_t i = 0; i < r.a.path.size(); ++i)
      std::cout << (i ? "," : "") << "[" << r.a.path[i].x() << "," << r.a.path[i].y() << "," << r.a.path[i].z() << "]";
    std::cout << "]" << liveJson(r) << "}\n";
  } else if (r.a.found) {
    std::cout << "path of " << r.a.distance_m << " m, " << r.a.path.size() << " waypoints:\n";
    for (const auto& w : r.a.path) std::printf("  %.2f %.2f %.2f\n", w.x(), w.y(), w.z());
  } else {
    std::cout << "no path through known-free space with " << q.clearance_m << " m clearance\n";
  }
  return r.a.found ? 0 : 1;
}

int cmdPlan(const Args& a) {
  if (a.opt.count("--live")) return cmdPlanLive(a);
  if (a.pos.size() != 7) usageError("plan MAP SX SY SZ GX GY GZ");
  const auto t = load(a.pos[0]);
  core::PlanOptions po;
  po.clearance_m = optNum(a, "--clearance", 1.0);
  po.resolution_m = optNum(a, "--resolution", std::max(0.5, t.options().min_cell_size_m));
  if (a.opt.count("--unknown")) {
    const std::string u = a.opt.at("--unknown");
    if (u != "blocked" && u != "free") usageError("--unknown expects blocked or free");
    po.unknown_is_free = u == "free";
  }
  const auto s = vec(a, 1, "plan"), g = vec(a, 4, "plan");
  const auto p = core::planPath(t, s, g, po);
  if (a.opt.count("--png")) {
    core::World w;
    bool hw = false;
    auto o = renderOptions(a, t, w, hw);
    o.region.lo = o.region.lo.cwiseMin(s.cwiseMin(g) - core::Vec3(5, 5, 0));
    o.region.hi = o.region.hi.cwiseMax(s.cwiseMax(g) + core::Vec3(5, 5, 0));
    o.title = p ? "planned path" : "no path found";
    if (p) o.paths.push_back({"PATH", {230, 30, 30}, p->waypoints});
    render::renderTopDown(t, o).write(a.opt.at("--png"));
  }
  if (a.json) {
    std::cout << "{\"found\":" << (p ? "true" : "false");
    if (p) {
      std::cout << ",\"length_m\":" << p->length_m << ",\"expanded\":" << p->expanded << ",\"waypoints\":[";
      for (size_t i = 0; i < p->waypoints.size(); ++i)
        std::cout << (i ? "," : "") << "[" << p->waypoints[i].x() << "," << p->waypoints[i].y() << ","
                  << p->waypoints[i].z() << "]";
      std::cout << "]";
    }
    std::cout << "}\n";
  } else if (p) {
    std::cout << "path of " << p->length_m << " m, " << p->waypoints.size() << " waypoints:\n";
    for (const auto& w : p->waypoints) std::printf("  %.2f %.2f %.2f\n", w.x(), w.y(), w.z());
  } else {
    std::cout << "no path through known-free space with " << po.clearance_m << " m clearance\n";
  }
  return p ? 0 : 1;
}

int cmdImportBt(const Args& a) {
  if (a.pos.size() != 2) usageError("import-bt IN.bt OUT.hmap");
  interchange::BtMap bt;
  try {
    bt = interchange::readBt(a.pos[0]);
  } catch (const interchange::BtFormatError& e) {
    std::cerr << "helimap-mapctl: rejected: " << e.what() << "\n";
    return 1;
  }
  core::KdTreeOptions o;
  o.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
  o.min_cell_size_m = optNum(a, "--min-cell", bt.resolution);
  core::KdTree t(o);
  size_t n = 0;
  try {
    n = interchange::importBt(bt, t);
  } catch (const interchange::BtFormatError& e) {
    std::cerr << "helimap-mapctl: rejected: " << e.what() << "\n";
    return 1;
  }
  io::atomicWriteFile(a.pos[1], core::encodeMap(t, "source=" + a.pos[0] + "\n"));
  std::cout << "imported " << n << " leaves (res " << bt.resolution << " m) into " << a.pos[1] << "\n";
  return 0;
}

}  // namespace

// The report after a mission (mapctl_report.cpp).
int cmdReport(const Args& a);

namespace {

struct Command {
  const char* name;
  const char* synopsis;  // after the name
  const char* summary;
  int (*run)(const Args&);
};

const Command kCommands[] = {
    {"info", "MAP", "bounds, leaves, nodes, memory, per-vehicle contributions", cmdInfo},
    {"at", "MAP X Y Z", "occupancy at a point and the leaf box holding it", cmdAt},
    {"box", "MAP X0 Y0 Z0 X1 Y1 Z1", "occupied / free / unknown leaves (cells) in a box", cmdBox},
    {"ray", "MAP X Y Z DX DY DZ [--max-range R]", "first occupied leaf along a ray (line of sight)", cmdRay},
    {"clearance", "MAP X Y Z [--radius R]", "distance to the nearest occupied leaf within R (default 20 m)",
     cmdClearance},
    {"export", "MAP (--csv|--ply|--ply-points|--bt) OUT [--include-free]",
     "the export CSV (docs/formats.md), PLY boxes or points, OctoMap .bt", cmdExport},
    {"render",
     "MAP OUT.png [--z-min Z --z-max Z] [--world W.yaml] [--flights F1.yaml,F2.yaml] [--px-per-m N] [--title T]",
     "top-down picture (a slice with a thin z range); .png, .svg or .pdf by OUT's extension", cmdRender},
    {"diff", "A B [--png OUT.png]", "leaves whose class (occupied/free/unknown) changed", cmdDiff},
    {"chart", "CSV OUT.png --x COL --y COL[,COL...] [--scale K[,K...]] [--labels 'L;L...'] [--x-label L] [--title T]",
     "a CSV (e.g. helimap-replay --trace-csv) as a line chart, one panel per y column", cmdChart},
    {"plan",
     "MAP SX SY SZ GX GY GZ [--clearance C] [--resolution R] [--unknown blocked|free] [--png OUT.png] [--world W.yaml]",
     "a path through known-free space (A*), its waypoints", cmdPlan},
    {"import-bt", "IN.bt OUT.hmap [--min-cell M]", "an OctoMap file as an a-priori map (validated)", cmdImportBt},
    {"report", "OUT_DIR [--vehicles 1,2,3] [--world W.yaml] [--flights 'F{vehicle}.yaml']",
     "after a mission: exports (CSV, PLY, .bt), pictures, local-window frames and local_window.gif, "
     "shared_growth.gif (state/history), plots (latency, CPU, memory, locks) and report.json",
     cmdReport},
    {"query-bench", "--live [--map N] X Y Z [--count N]",
     "round-trip latency of live queries (point, ray, clearance, box) near X Y Z: p50/p99/max as JSON", cmdQueryBench},
};

void usage(std::ostream& o) {
  o << kUsageHead;
  for (const auto& c : kCommands) o << "  " << c.name << " " << c.synopsis << "\n      " << c.summary << "\n";
  o << kUsageTail;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h") {
    usage(std::cout);
    return argc < 2 ? 2 : 0;
  }
  const std::string cmd = argv[1];
  Args a;
  for (int i = 2; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--json")
      a.json = true;
    else if (s == "--include-free" || s == "--csv" || s == "--ply" || s == "--ply-points" || s == "--bt" ||
             s == "--live")
      a.opt[s] = "1";
    else if (s == "--help") {
      usage(std::cout);
      return 0;
    } else if (s.rfind("--", 0) == 0) {
      if (i + 1 >= argc) usageError(s + " needs a value");
      a.opt[s] = argv[++i];
    } else {
      a.pos.push_back(s);
    }
  }
  const Command* c = nullptr;
  for (const auto& k : kCommands)
    if (cmd == k.name) c = &k;
  if (!c) usageError("unknown command '" + cmd + "'");
  try {
    return c->run(a);
  } catch (const config::ConfigError& e) {
    std::cerr << "helimap-mapctl: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "helimap-mapctl: error: " << e.what() << "\n";
    return 1;
  }
}

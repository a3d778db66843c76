// helimap-mapctl report OUT_DIR: what a mission leaves for people to look at,
// made after the mission from its durable state (OUT_DIR/state):
//  * per map (vehicleN.hmap, shared.hmap): the export CSV, PLY boxes, OctoMap
//    .bt, a top-down picture and a horizontal slice at the flights' height;
//  * per vehicle with local-window frames (OUT_DIR/local_frames/heliN/*.hwin,
//    written by the local mapper): a PNG per frame and local_window.gif;
//  * with shared-map snapshots (OUT_DIR/state/history/shared_*.hmap, the
//    merger's history_period_s): shared_growth.gif;
//  * plots of the mission, where the launcher left their data: latency
//    histograms (latency_hist.csv), CPU per process and map memory over time
//    (metrics.csv), the lock timeline (state/lock_log.csv);
//  * OUT_DIR/report.json: the maps' figures and what was drawn.
#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/interchange/interchange.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/render/animation.hpp"
#include "helimap/render/image.hpp"
#include "mapctl.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <set>
#include <sstream>

using namespace helimap;
namespace fs = std::filesystem;

namespace {

std::vector<int> parseVehicles(const std::string& s) {
  std::vector<int> v;
  std::stringstream ss(s);
  for (std::string x; std::getline(ss, x, ',');) {
    char* end = nullptr;
    const long n = std::strtol(x.c_str(), &end, 10);
    if (x.empty() || *end != '\0' || n < 1 || n > 100000)
      throw config::ConfigError("--vehicles expects ids like 1,2,3, got '" + s + "'");
    v.push_back(static_cast<int>(n));
  }
  return v;
}

// Every vehicleN.hmap in the state directory.
std::vector<int> vehiclesIn(const fs::path& state) {
  std::vector<int> v;
  if (!fs::is_directory(state)) return v;
  for (const auto& e : fs::directory_iterator(state)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("vehicle", 0) == 0 && e.path().extension() == ".hmap") {
      const std::string id = n.substr(7, n.size() - 7 - 5);
      if (!id.empty() && std::all_of(id.begin(), id.end(), ::isdigit)) v.push_back(std::stoi(id));
    }
  }
  std::sort(v.begin(), v.end());
  return v;
}

// At most `cap` of `n` items, evenly spread, the last always among them (animations of long missions).
std::vector<size_t> spread(size_t n, size_t cap) {
  std::vector<size_t> k;
  if (n == 0) return k;
  if (n <= cap) {
    for (size_t i = 0; i < n; ++i) k.push_back(i);
    return k;
  }
  for (size_t i = 0; i < cap; ++i) k.push_back(i * (n - 1) / (cap - 1));
  return k;
}
constexpr size_t kMaxGifFrames = 150;

// The local-window frames of one vehicle: a PNG each and local_window.gif.
size_t renderFrames(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".hwin") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<render::Picture> frames;
  const auto keep = spread(files.size(), kMaxGifFrames);
  size_t next = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    const fs::path& f = files[i];
    const auto bytes = io::readFile(f.string(), size_t(1) << 28);
    if (!bytes) continue;
    try {
      const core::WindowFrame w = core::decodeWindowFrame(*bytes);
      char title[96];
      std::snprintf(title, sizeof title, "local map of helicopter %u, t = %.1f s", w.vehicle_id, w.stamp_ns * 1e-9);
      fs::path png = f;
      png.replace_extension(".png");
      // 6 px a cell, fewer for a window too wide for that (a picture is at most 20000 px)
      const int px = std::clamp(20000 / std::max({1, w.dims[0], w.dims[1]}), 1, 6);
      render::Picture pic = render::renderLocalWindow(w, title, px);
      pic.write(png.string());
      while (next < keep.size() && keep[next] < i) ++next;
      if (next < keep.size() && keep[next] == i) frames.push_back(std::move(pic));
    } catch (const std::exception& e) {  // a frame that cannot be read or drawn takes nothing else with it
      std::cerr << "helimap-mapctl: report: " << f.string() << " skipped: " << e.what() << "\n";
    }
  }
  fs::remove(dir / "index.html");  // the player of earlier versions: the GIF replaces it
  if (!frames.empty()) render::writeGif((dir / "local_window.gif").string(), frames, {0.4, 2.0, true});
  return frames.size();
}

std::vector<std::string> splitCsv(std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string f; std::getline(ss, f, ',');) out.push_back(f);
  return out;
}

// Each row of a CSV file after its header, split, to `row` (streamed: a long mission's file is
// not held whole). A file that is not a regular file or has another header is skipped, named.
void eachCsvRow(const fs::path& file, const std::string& header,
                const std::function<void(const std::vector<std::string>&)>& row) {
  std::error_code ec;
  if (!fs::exists(file, ec)) return;
  if (!fs::is_regular_file(file, ec)) {
    std::cerr << "helimap-mapctl: report: " << file.string() << ": not a regular file: skipped\n";
    return;
  }
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line)) return;
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line.rfind(header, 0) != 0) {
    std::cerr << "helimap-mapctl: report: " << file.string() << ": not the expected header '" << header
              << "': skipped\n";
    return;
  }
  while (std::getline(in, line))
    if (!line.empty()) row(splitCsv(line));
}

bool number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == 0 && std::isfinite(v);
}
// A whole number in [lo, hi].
bool whole(const std::string& s, double lo, double hi, double& v) {
  return number(s, v) && v >= lo && v <= hi && v == std::floor(v);
}

const render::Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
                                {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
render::Rgb colour(size_t i) {
  return kPalette[i % (sizeof kPalette / sizeof kPalette[0])];
}

// latency_hist.csv (the launcher): a histogram per stage, a bar per vehicle.
std::vector<std::string> plotLatency(const fs::path& out) {
  std::vector<std::string> wrote;
  // stage -> vehicle -> bin (le_us = 2^bin) -> count
  std::map<std::string, std::map<uint32_t, std::map<int, double>>> h;
  constexpr int kTop = 25;  // the histograms' last bin (2^25 us), which also counts everything slower
  eachCsvRow(out / "latency_hist.csv", "vehicle,stage,le_us,count", [&](const std::vector<std::string>& r) {
    double v = 0, le = 0, n = 0;
    if (r.size() != 4 || (r[1] != "stamp_to_local" && r[1] != "stamp_to_shared") || !whole(r[0], 0, 4294967295.0, v) ||
        !whole(r[2], 1, std::ldexp(1.0, kTop), le) || !whole(r[3], 0, 1e18, n))
      return;
    int bin = 0;
    const double l = std::frexp(le, &bin);  // le = 0.5 * 2^bin for a power of two
    if (l != 0.5) return;                   // not a bin's edge
    h[r[1]][static_cast<uint32_t>(v)][bin - 1] = n;
  });
  for (const auto& [stage, per_vehicle] : h) {
    int lo = kTop, hi = 0;
    for (const auto& [v, bins] : per_vehicle)
      for (const auto& [b, n] : bins) lo = std::min(lo, b), hi = std::max(hi, b);
    if (lo > hi) continue;
    std::vector<std::string> labels;
    for (int b = lo; b <= hi; ++b) {
      const double ms = std::ldexp(1.0, b) / 1000.0;
      char t[32];
      if (b == kTop)
        std::snprintf(t, sizeof t, "> %.0f", ms / 2);  // the last bin: everything slower too
      else
        std::snprintf(t, sizeof t, ms < 1 ? "%.3f" : ms < 100 ? "%.1f" : "%.0f", ms);
      labels.push_back(t);
    }
    std::vector<render::ChartSeries> series;
    for (const auto& [v, bins] : per_vehicle) {
      render::ChartSeries sr{"heli " + std::to_string(v), {}, colour(series.size())};
      for (int b = lo; b <= hi; ++b) sr.y.push_back(bins.count(b) ? bins.at(b) : 0.0);
      series.push_back(sr);
    }
    const bool local = stage == "stamp_to_local";
    const std::string name = local ? "latency_local.png" : "latency_shared.png";
    render::renderHistogram(local ? "latency: a laser sample's stamp to the local map"
                                  : "latency: a laser sample's stamp to the shared map",
                            "latency (ms), the upper edge of each bin (bins double)",
                            local ? "laser samples" : "deltas applied (by their oldest sample)", labels, series)
        .write((out / name).string());
    wrote.push_back(name);
  }
  return wrote;
}

// metrics.csv (the launcher): CPU per process and map memory over time.
std::vector<std::string> plotMetrics(const fs::path& out) {
  std::vector<std::string> wrote;
  // (name, metric) -> t -> value
  std::map<std::pair<std::string, std::string>, std::map<double, double>> m;
  std::set<double> times;
  eachCsvRow(out / "metrics.csv", "t_s,name,metric,value", [&](const std::vector<std::string>& r) {
    double t = 0, v = 0;
    if (r.size() != 4 || !number(r[0], t) || !number(r[3], v) || m.size() > 10000) return;
    m[{r[1], r[2]}][t] = v;
    times.insert(t);
  });
  if (times.size() < 3) return wrote;
  // at most ~2000 points a series (a day-long mission has 86 400): every k-th sample time
  std::vector<double> x;
  const size_t step = std::max<size_t>(1, times.size() / 2000);
  size_t i = 0;
  for (double t : times)
    if (i++ % step == 0 || t == *times.rbegin()) x.push_back(t);
  auto seriesOf = [&](const std::map<double, double>& pts, double scale) {
    std::vector<double> y;
    for (double t : x) {
      const auto it = pts.find(t);
      y.push_back(it != pts.end() ? it->second * scale : NAN);
    }
    return y;
  };
  // CPU: the share of one core between samples, one panel per kind of process
  const auto wall = m.find({"launch", "wall_s"});
  if (wall != m.end()) {
    const std::map<double, double>& w = wall->second;
    std::map<std::string, std::vector<render::ChartSeries>> kinds;
    for (const auto& [key, pts] : m) {
      if (key.second != "cpu_s") continue;
      const std::string kind = key.first.substr(0, key.first.find('.'));
      std::vector<double> y(x.size(), NAN);
      for (size_t k = 1; k < x.size(); ++k) {
        const auto a = pts.find(x[k - 1]), b = pts.find(x[k]);
        const auto wa = w.find(x[k - 1]), wb = w.find(x[k]);
        if (a == pts.end() || b == pts.end() || wa == w.end() || wb == w.end()) continue;
        const double dt = wb->second - wa->second;
        if (dt > 0) y[k] = std::max(0.0, (b->second - a->second) / dt * 100.0);
      }
      auto& kd = kinds[kind];
      kd.push_back({key.first, y, colour(kd.size())});
    }
    std::vector<render::ChartPanel> panels;
    for (auto& [kind, series] : kinds) panels.push_back({kind + ": CPU (% of one core)", series});
    if (!panels.empty() && panels.size() <= 32) {
      render::renderChart("CPU per process over the mission", "mission time (s)", x, panels, 1000, 150)
          .write((out / "cpu.png").string());
      wrote.push_back("cpu.png");
    }
  }
  std::vector<render::ChartSeries> mem, leaves;
  for (const auto& [key, pts] : m) {
    if (key.first.rfind("map:", 0) != 0) continue;
    const std::string id = key.first.substr(4);
    const std::string label = id == "shared" ? "shared map" : "heli " + id;
    if (key.second == "memory_bytes") mem.push_back({label, seriesOf(pts, 1e-6), colour(mem.size())});
    if (key.second == "leaves") leaves.push_back({label, seriesOf(pts, 1e-3), colour(leaves.size())});
  }
  std::vector<render::ChartPanel> panels;
  if (!mem.empty()) panels.push_back({"map memory (MB)", mem});
  if (!leaves.empty()) panels.push_back({"leaves (thousands)", leaves});
  if (!panels.empty()) {
    render::renderChart("the maps over the mission", "mission time (s)", x, panels, 1000, 220)
        .write((out / "memory.png").string());
    wrote.push_back("memory.png");
  }
  return wrote;
}

// state/lock_log.csv (the merger): who held the lock when, since the merger last started.
std::vector<std::string> plotLocks(const fs::path& out) {
  std::map<uint32_t, size_t> row_of;
  std::map<uint32_t, double> held_since;
  std::vector<render::Span> spans;
  const render::Rgb kHeld{31, 119, 180}, kExpired{214, 39, 40}, kRefused{255, 127, 14};
  auto rowOf = [&](uint32_t v) { return row_of.emplace(v, row_of.size()).first->second; };
  double last_t = 0;
  eachCsvRow(out / "state" / "lock_log.csv", "t_ns,event,vehicle,token,expiry_ns,detail",
             [&](const std::vector<std::string>& r) {
               double t = 0, v = 0;
               if (r.size() < 3 || !number(r[0], t)) return;
               t *= 1e-9;
               const std::string& e = r[1];
               if (e == "start") {  // the log is appended across runs: what follows the last start
                 row_of.clear(), held_since.clear(), spans.clear();
                 return;
               }
               last_t = std::max(last_t, t);
               if (!whole(r[2], 1, 4294967295.0, v) || row_of.size() > 1000) return;
               const auto veh = static_cast<uint32_t>(v);
               if (e == "grant") {
                 rowOf(veh);
                 held_since[veh] = t;
               } else if (e == "release" || e == "expire") {
                 const auto h = held_since.find(veh);
                 if (h == held_since.end()) return;
                 spans.push_back({rowOf(veh), h->second, std::max(t, h->second), e == "expire" ? kExpired : kHeld});
                 held_since.erase(h);
               } else if (e == "deny" || e == "reject_token" || e == "invalid") {
                 spans.push_back({rowOf(veh), t, t, kRefused});
               }
             });
  for (const auto& [veh, t0] : held_since)
    spans.push_back({row_of[veh], t0, std::max(t0, last_t), kHeld});  // still held
  if (spans.empty()) return {};
  // rows in vehicle order
  std::vector<std::string> labels(row_of.size());
  std::map<size_t, size_t> order;
  size_t k = 0;
  for (const auto& [veh, r] : row_of) labels[k] = "heli " + std::to_string(veh), order[r] = k++;
  for (auto& sp : spans) sp.row = order[sp.row];
  const std::vector<render::SpanKind> legend{
      {"held, released", kHeld}, {"held, expired", kExpired}, {"refused (deny, token, invalid)", kRefused}};
  render::renderTimeline("the shared map's lock: who held it when (shade: share of the time held)", "mission time (s)",
                         labels, spans, legend)
      .write((out / "locks.png").string());
  // the two seconds with the most leases begun in them, where each lease shows
  std::vector<double> starts;
  for (const auto& sp : spans) starts.push_back(sp.t0);
  std::sort(starts.begin(), starts.end());
  size_t best = 0, best_n = 0;
  for (size_t a = 0, b = 0; a < starts.size(); ++a) {
    while (b < starts.size() && starts[b] < starts[a] + 2.0) ++b;
    if (b - a > best_n) best_n = b - a, best = a;
  }
  const double w0 = starts[best] - 0.1, w1 = w0 + 2.0;
  std::vector<render::Span> zoom;
  for (const auto& sp : spans)
    if (sp.t1 >= w0 && sp.t0 <= w1) zoom.push_back({sp.row, std::max(sp.t0, w0), std::min(sp.t1, w1), sp.color});
  if (zoom.empty()) return {"locks.png"};
  char title[96];
  std::snprintf(title, sizeof title, "the lock from %.1f s to %.1f s", w0, w1);
  render::renderTimeline(title, "mission time (s)", labels, zoom, legend).write((out / "locks_zoom.png").string());
  return {"locks.png", "locks_zoom.png"};
}

// state/history/shared_<ms>.hmap (the merger's history_period_s) and the final state/shared.hmap:
// shared_growth.gif. The directory may hold several missions' copies (the merger keeps its
// history_keep newest): the last mission's are those after the last fall of the mission time in
// the order the files were written.
size_t renderGrowth(const fs::path& out, const render::RenderOptions& base) {
  const fs::path dir = out / "state" / "history";
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  struct Copy {
    fs::file_time_type written;
    double ms;
    fs::path file;
  };
  std::vector<Copy> copies;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    double ms = 0;
    if (e.path().extension() != ".hmap" || n.rfind("shared_", 0) != 0 || !e.is_regular_file(ec) ||
        !number(n.substr(7, n.size() - 7 - 5), ms))
      continue;
    copies.push_back({e.last_write_time(ec), ms, e.path()});
  }
  std::sort(copies.begin(), copies.end(),
            [](const Copy& a, const Copy& b) { return a.written != b.written ? a.written < b.written : a.ms < b.ms; });
  size_t from = 0;
  for (size_t i = 1; i < copies.size(); ++i)
    if (copies[i].ms < copies[i - 1].ms) from = i;
  std::vector<std::pair<fs::path, std::string>> files;  // file, when
  for (size_t i = from; i < copies.size(); ++i) {
    char when[48];
    std::snprintf(when, sizeof when, "t = %.0f s", copies[i].ms / 1000.0);
    files.emplace_back(copies[i].file, when);
  }
  if (files.empty()) return 0;
  if (fs::exists(out / "state" / "shared.hmap")) files.emplace_back(out / "state" / "shared.hmap", "the end");
  std::vector<render::Picture> frames;
  for (size_t i : spread(files.size(), kMaxGifFrames)) {
    const auto& [f, when] = files[i];
    try {
      const core::KdTree t = io::loadAnyMap(f.string());
      render::RenderOptions o = base;
      char title[128];
      std::snprintf(title, sizeof title, "the shared map at %s (%zu leaves)", when.c_str(), t.leafCount());
      o.title = title;
      frames.push_back(render::renderTopDown(t, o));
    } catch (const std::exception& e) {
      std::cerr << "helimap-mapctl: report: " << f.string() << " skipped: " << e.what() << "\n";
    }
  }
  if (!frames.empty()) render::writeGif((out / "shared_growth.gif").string(), frames, {0.5, 3.0, true});
  return frames.size();
}

}  // namespace

int cmdReport(const helimap_mapctl::Args& a) {
  if (a.pos.size() != 1) throw config::ConfigError("report OUT_DIR");
  const std::string out_dir = a.pos[0];
  if (!fs::is_directory(out_dir)) {
    std::cerr << "helimap-mapctl: report: " << out_dir << " is not a directory\n";
    return 1;
  }
  const fs::path state = fs::path(out_dir) / "state";
  const std::vector<int> vehicles =
      a.opt.count("--vehicles") ? parseVehicles(a.opt.at("--vehicles")) : vehiclesIn(state);
  const std::string world_path = a.opt.count("--world") ? a.opt.at("--world") : "";
  const std::string flight_pattern = a.opt.count("--flights") ? a.opt.at("--flights") : "";

  core::World world;
  const bool have_world = !world_path.empty();
  if (have_world) world = config::loadWorld(world_path);
  std::vector<render::Path> paths;
  static const render::Rgb colors[] = {{230, 30, 120}, {255, 120, 0}, {0, 160, 160}, {120, 60, 200}};
  if (!flight_pattern.empty())
    for (int v : vehicles) {
      std::string f = flight_pattern;
      const auto p = f.find("{vehicle}");
      if (p != std::string::npos) f.replace(p, 9, std::to_string(v));
      if (!fs::exists(f)) continue;
      render::Path path;
      path.label = "heli " + std::to_string(v);
      path.color = colors[(v - 1) % 4];
      for (const auto& s : core::simulateFlight(config::loadFlightPlan(f).plan, 10))
        path.points.push_back(s.pose.position);
      paths.push_back(path);
    }
  render::RenderOptions view;
  view.region = {core::Vec3(-75, -75, -1000), core::Vec3(75, 75, 1000)};
  view.px_per_m = 5;
  view.world = have_world ? &world : nullptr;
  auto picture = [&](const core::KdTree& t, const std::string& name, const std::string& title,
                     const std::vector<render::Path>& ps) {
    render::RenderOptions o = view;
    o.title = title;
    o.paths = ps;
    render::renderTopDown(t, o).write((fs::path(out_dir) / (name + ".png")).string());
    // a horizontal slice at the flights' height (9-10 m above the ground)
    o.region.lo.z() = -10.5;
    o.region.hi.z() = -8.5;
    o.title = title + ", slice 8.5-10.5 m above ground";
    renderTopDown(t, o).write((fs::path(out_dir) / (name + "_slice_9m.png")).string());
  };
  std::ostringstream js;
  js << "{\n  \"maps\": [\n";
  bool first = true;
  size_t maps = 0;
  auto one = [&](const std::string& name, const std::string& file) {
    if (!fs::exists(file)) return;
    const core::KdTree t = io::loadAnyMap(file);
    io::writeMapCsvFile(t, (fs::path(out_dir) / (name + ".csv")).string(), false);
    interchange::writePly(t, (fs::path(out_dir) / (name + ".ply")).string(), true);
    interchange::writeBt(t, (fs::path(out_dir) / (name + ".bt")).string());
    std::vector<render::Path> ps;
    if (name == "shared") {
      ps = paths;
    } else {
      for (const auto& p : paths)
        if (p.label == "heli " + name.substr(7)) ps.push_back(p);
    }
    const std::string title =
        name == "shared" ? "shared map of all helicopters" : "global map of helicopter " + name.substr(7);
    picture(t, name, title, ps);
    size_t occ = 0, freec = 0;
    t.forEachLeaf([&](const core::Leaf& l) {
      occ += l.value > 0;
      freec += l.value < 0;
    });
    js << (first ? "" : ",\n") << "    {\"map\": \"" << name << "\", \"file\": \"" << file
       << "\", \"leaves\": " << t.leafCount() << ", \"nodes\": " << t.nodeCount()
       << ", \"memory_bytes\": " << t.memoryBytes() << ", \"occupied_leaves\": " << occ
       << ", \"free_leaves\": " << freec << "}";
    first = false;
    ++maps;
  };
  for (int v : vehicles)
    one("vehicle" + std::to_string(v), (state / ("vehicle" + std::to_string(v) + ".hmap")).string());
  one("shared", (state / "shared.hmap").string());
  js << "\n  ],\n  \"local_frames\": [";
  size_t frames = 0;
  first = true;
  for (int v : vehicles) {
    const fs::path dir = fs::path(out_dir) / "local_frames" / ("heli" + std::to_string(v));
    if (!fs::is_directory(dir)) continue;
    size_t n = 0;
    try {
      n = renderFrames(dir);
    } catch (const std::exception& e) {
      std::cerr << "helimap-mapctl: report: " << dir.string() << ": the frames were not all drawn: " << e.what()
                << "\n";
    }
    js << (first ? "" : ", ") << "{\"vehicle\": " << v << ", \"frames\": " << n << "}";
    first = false;
    frames += n;
  }
  render::RenderOptions growth = view;
  growth.paths = paths;
  size_t growth_frames = 0;
  try {
    growth_frames = renderGrowth(fs::path(out_dir), growth);
  } catch (const std::exception& e) {
    std::cerr << "helimap-mapctl: report: shared_growth.gif not drawn: " << e.what() << "\n";
  }
  std::vector<std::string> plots;
  for (auto* plot : {plotLatency, plotMetrics, plotLocks}) {
    try {
      for (const auto& p : plot(fs::path(out_dir))) plots.push_back(p);
    } catch (const std::exception& e) {  // a plot that cannot be drawn takes nothing else with it
      std::cerr << "helimap-mapctl: report: a plot was not drawn: " << e.what() << "\n";
    }
  }
  js << "],\n  \"shared_growth_frames\": " << growth_frames << ",\n  \"plots\": [";
  for (size_t i = 0; i < plots.size(); ++i) js << (i ? ", " : "") << "\"" << plots[i] << "\"";
  js << "]\n}\n";
  io::atomicWriteFile((fs::path(out_dir) / "report.json").string(), js.str());
  if (a.json)
    std::cout << js.str();
  else
    std::cout << "report: " << maps << " maps exported and drawn, " << frames << " local-window frames drawn, "
              << growth_frames << " shared-map snapshots animated, " << plots.size() << " plots; "
              << (fs::path(out_dir) / "report.json").string() << "\n";
  return maps ? 0 : 1;
}

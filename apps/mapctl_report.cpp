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

// The local-window frames of one vehicle: a PNG each and local_window.gif.
size_t renderFrames(const fs::path& dir) {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".hwin") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<render::Picture> frames;
  for (const auto& f : files) {
    const auto bytes = io::readFile(f.string(), size_t(1) << 28);
    if (!bytes) continue;
    core::WindowFrame w;
    try {
      w = core::decodeWindowFrame(*bytes);
    } catch (const core::MapFormatError& e) {
      std::cerr << "helimap-mapctl: report: " << f.string() << " skipped: " << e.what() << "\n";
      continue;
    }
    char title[96];
    std::snprintf(title, sizeof title, "local map of helicopter %u, t = %.1f s", w.vehicle_id, w.stamp_ns * 1e-9);
    fs::path png = f;
    png.replace_extension(".png");
    frames.push_back(render::renderLocalWindow(w, title, 6));
    frames.back().write(png.string());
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

// Rows of a CSV file after its header, split; a row that does not parse is the caller's to skip.
std::vector<std::vector<std::string>> readCsv(const fs::path& file, const std::string& header) {
  std::ifstream in(file);
  std::string line;
  if (!std::getline(in, line)) return {};
  if (!line.empty() && line.back() == '\r') line.pop_back();
  if (line.rfind(header, 0) != 0) {
    std::cerr << "helimap-mapctl: report: " << file.string() << ": not the expected header '" << header
              << "': skipped\n";
    return {};
  }
  std::vector<std::vector<std::string>> rows;
  while (std::getline(in, line))
    if (!line.empty()) rows.push_back(splitCsv(line));
  return rows;
}

bool number(const std::string& s, double& v) {
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == 0 && std::isfinite(v);
}

const render::Rgb kPalette[] = {{31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
                                {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
render::Rgb colour(size_t i) {
  return kPalette[i % (sizeof kPalette / sizeof kPalette[0])];
}

// latency_hist.csv (the launcher): a histogram per stage, a bar per vehicle.
std::vector<std::string> plotLatency(const fs::path& out) {
  std::vector<std::string> wrote;
  // stage -> vehicle -> le_us -> count
  std::map<std::string, std::map<int, std::map<uint64_t, double>>> h;
  for (const auto& r : readCsv(out / "latency_hist.csv", "vehicle,stage,le_us,count")) {
    double v = 0, le = 0, n = 0;
    if (r.size() != 4 || !number(r[0], v) || !number(r[2], le) || !number(r[3], n) || le < 1) continue;
    h[r[1]][static_cast<int>(v)][static_cast<uint64_t>(le)] = n;
  }
  for (const auto& [stage, per_vehicle] : h) {
    std::set<uint64_t> edges;
    for (const auto& [v, bins] : per_vehicle)
      for (const auto& [le, n] : bins) edges.insert(le);
    if (edges.empty()) continue;
    std::vector<std::string> labels;
    std::vector<uint64_t> all;
    for (uint64_t le = *edges.begin(); le <= *edges.rbegin(); le *= 2) {
      all.push_back(le);
      char b[32];
      std::snprintf(b, sizeof b, le < 1000 ? "%.3f" : le < 100000 ? "%.1f" : "%.0f", static_cast<double>(le) / 1000.0);
      labels.push_back(b);
    }
    std::vector<render::ChartSeries> series;
    for (const auto& [v, bins] : per_vehicle) {
      render::ChartSeries sr{"heli " + std::to_string(v), {}, colour(series.size())};
      for (uint64_t le : all) sr.y.push_back(bins.count(le) ? bins.at(le) : 0.0);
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
  for (const auto& r : readCsv(out / "metrics.csv", "t_s,name,metric,value")) {
    double t = 0, v = 0;
    if (r.size() != 4 || !number(r[0], t) || !number(r[3], v)) continue;
    m[{r[1], r[2]}][t] = v;
    times.insert(t);
  }
  if (times.size() < 3) return wrote;
  const std::vector<double> x(times.begin(), times.end());
  auto seriesOf = [&](const std::map<double, double>& pts, double scale) {
    std::vector<double> y;
    for (double t : x) y.push_back(pts.count(t) ? pts.at(t) * scale : NAN);
    return y;
  };
  // CPU: the share of one core between samples, one panel per kind of process
  const auto wall = m.find({"launch", "wall_s"});
  if (wall != m.end()) {
    std::map<std::string, std::vector<render::ChartSeries>> kinds;
    for (const auto& [key, pts] : m) {
      if (key.second != "cpu_s") continue;
      const std::string kind = key.first.substr(0, key.first.find('.'));
      std::vector<double> y(x.size(), NAN);
      for (size_t i = 1; i < x.size(); ++i) {
        const std::map<double, double>& w = wall->second;
        const auto a = pts.find(x[i - 1]), b = pts.find(x[i]);
        const auto wa = w.find(x[i - 1]), wb = w.find(x[i]);
        if (a == pts.end() || b == pts.end() || wa == w.end() || wb == w.end()) continue;
        const double dt = wb->second - wa->second;
        if (dt > 0) y[i] = std::max(0.0, (b->second - a->second) / dt * 100.0);
      }
      auto& k = kinds[kind];
      k.push_back({key.first, y, colour(k.size())});
    }
    std::vector<render::ChartPanel> panels;
    for (auto& [kind, series] : kinds) panels.push_back({kind + ": CPU (% of one core)", series});
    if (!panels.empty()) {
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
  if (!mem.empty()) {
    render::renderChart("the maps over the mission", "mission time (s)", x,
                        std::vector<render::ChartPanel>{{"map memory (MB)", mem}, {"leaves (thousands)", leaves}}, 1000,
                        220)
        .write((out / "memory.png").string());
    wrote.push_back("memory.png");
  }
  return wrote;
}

// state/lock_log.csv (the merger): who held the lock when, in the last run.
std::vector<std::string> plotLocks(const fs::path& out) {
  const auto rows = readCsv(out / "state" / "lock_log.csv", "t_ns,event,vehicle,token,expiry_ns,detail");
  size_t from = 0;  // the log is appended across runs: the last run's rows
  for (size_t i = 0; i < rows.size(); ++i)
    if (!rows[i].empty() && rows[i].size() > 1 && rows[i][1] == "start") from = i;
  std::map<int, size_t> row_of;
  std::map<int, double> held_since;
  std::vector<render::Span> spans;
  const render::Rgb kHeld{31, 119, 180}, kExpired{214, 39, 40}, kRefused{255, 127, 14};
  auto rowOf = [&](int v) { return row_of.emplace(v, row_of.size()).first->second; };
  for (size_t i = from; i < rows.size(); ++i) {
    const auto& r = rows[i];
    double t = 0, v = 0;
    if (r.size() < 3 || !number(r[0], t) || !number(r[2], v) || v < 1) continue;
    const int veh = static_cast<int>(v);
    t *= 1e-9;
    const std::string& e = r[1];
    if (e == "grant") {
      rowOf(veh);
      held_since[veh] = t;
    } else if (e == "release" || e == "expire") {
      const auto h = held_since.find(veh);
      if (h == held_since.end()) continue;
      spans.push_back({rowOf(veh), h->second, std::max(t, h->second), e == "expire" ? kExpired : kHeld});
      held_since.erase(h);
    } else if (e == "deny" || e == "reject_token" || e == "invalid") {
      spans.push_back({rowOf(veh), t, t, kRefused});
    }
  }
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
  // two seconds in the middle of the busiest stretch, where each lease shows
  double lo = spans.front().t0, hi = spans.front().t1;
  for (const auto& sp : spans) lo = std::min(lo, sp.t0), hi = std::max(hi, sp.t1);
  const double mid = (lo + hi) / 2, w0 = mid - 1, w1 = mid + 1;
  std::vector<render::Span> zoom;
  for (const auto& sp : spans)
    if (sp.t1 >= w0 && sp.t0 <= w1) zoom.push_back({sp.row, std::max(sp.t0, w0), std::min(sp.t1, w1), sp.color});
  if (zoom.empty()) return {"locks.png"};
  char title[96];
  std::snprintf(title, sizeof title, "the lock from %.1f s to %.1f s", w0, w1);
  render::renderTimeline(title, "mission time (s)", labels, zoom, legend).write((out / "locks_zoom.png").string());
  return {"locks.png", "locks_zoom.png"};
}

// state/history/shared_<ms>.hmap (the merger's history_period_s): shared_growth.gif.
size_t renderGrowth(const fs::path& out, const render::RenderOptions& base) {
  const fs::path dir = out / "state" / "history";
  if (!fs::is_directory(dir)) return 0;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".hmap" && e.path().filename().string().rfind("shared_", 0) == 0)
      files.push_back(e.path());
  std::sort(files.begin(), files.end());
  std::vector<render::Picture> frames;
  for (const auto& f : files) {
    std::optional<core::KdTree> t;
    try {
      t.emplace(io::loadAnyMap(f.string()));
    } catch (const std::exception& e) {
      std::cerr << "helimap-mapctl: report: " << f.string() << " skipped: " << e.what() << "\n";
      continue;
    }
    const std::string stem = f.stem().string();
    const double ms = std::strtod(stem.c_str() + 7, nullptr);
    render::RenderOptions o = base;
    char title[96];
    std::snprintf(title, sizeof title, "the shared map at t = %.0f s (%zu leaves)", ms / 1000.0, t->leafCount());
    o.title = title;
    frames.push_back(render::renderTopDown(*t, o));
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
    const size_t n = renderFrames(dir);
    js << (first ? "" : ", ") << "{\"vehicle\": " << v << ", \"frames\": " << n << "}";
    first = false;
    frames += n;
  }
  render::RenderOptions growth = view;
  growth.paths = paths;
  const size_t growth_frames = renderGrowth(fs::path(out_dir), growth);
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

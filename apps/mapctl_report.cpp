// helimap-mapctl report OUT_DIR: what a mission leaves for people to look at,
// made after the mission from its durable state (OUT_DIR/state):
//  * per map (vehicleN.hmap, shared.hmap): the export CSV, PLY boxes, OctoMap
//    .bt, a top-down picture and a horizontal slice at the flights' height;
//  * per vehicle with local-window frames (OUT_DIR/local_frames/heliN/*.hwin,
//    written by the local mapper): a PNG per frame and index.html playing them;
//  * OUT_DIR/report.json: the maps' figures.
#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/interchange/interchange.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/render/image.hpp"
#include "mapctl.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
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

// The local-window frames of one vehicle: PNGs and a page that plays them.
size_t renderFrames(const fs::path& dir, int vehicle) {
  std::vector<fs::path> frames;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".hwin") frames.push_back(e.path());
  std::sort(frames.begin(), frames.end());
  size_t n = 0;
  for (const auto& f : frames) {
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
    std::snprintf(title, sizeof title, "LOCAL MAP, HELI %u, T %.1f S", w.vehicle_id, w.stamp_ns * 1e-9);
    fs::path png = f;
    png.replace_extension(".png");
    render::renderLocalWindow(w, title, 6).writePng(png.string());
    ++n;
  }
  std::ostringstream html;
  html << "<!doctype html><title>local map, heli " << vehicle << "</title><body style='background:#fff'>"
       << "<img id=f src='frame_0000.png'><p id=n></p><script>let i=0;const n=" << n
       << ";setInterval(()=>{i=(i+1)%n;const "
          "s=String(i).padStart(4,'0');document.getElementById('f').src='frame_'+s+'.png';"
          "document.getElementById('n').textContent='frame '+i+' of '+n;},400);</script></body>\n";
  io::atomicWriteFile((dir / "index.html").string(), html.str());
  return n;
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
      path.label = "HELI " + std::to_string(v);
      path.color = colors[(v - 1) % 4];
      for (const auto& s : core::simulateFlight(config::loadFlightPlan(f).plan, 10))
        path.points.push_back(s.pose.position);
      paths.push_back(path);
    }
  auto picture = [&](const core::KdTree& t, const std::string& name, const std::string& title,
                     const std::vector<render::Path>& ps) {
    render::RenderOptions o;
    o.region = {core::Vec3(-75, -75, -1000), core::Vec3(75, 75, 1000)};
    o.px_per_m = 5;
    o.title = title;
    o.world = have_world ? &world : nullptr;
    o.paths = ps;
    render::renderTopDown(t, o).writePng((fs::path(out_dir) / (name + ".png")).string());
    // a horizontal slice at the flights' height (9-10 m above the ground)
    o.region.lo.z() = -10.5;
    o.region.hi.z() = -8.5;
    o.title = title + " - SLICE 8.5-10.5 M";
    renderTopDown(t, o).writePng((fs::path(out_dir) / (name + "_slice_9m.png")).string());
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
        if (p.label == "HELI " + name.substr(7)) ps.push_back(p);
    }
    const std::string title =
        name == "shared" ? "SHARED MAP OF ALL HELICOPTERS" : "GLOBAL MAP OF HELICOPTER " + name.substr(7);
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
    const size_t n = renderFrames(dir, v);
    js << (first ? "" : ", ") << "{\"vehicle\": " << v << ", \"frames\": " << n << "}";
    first = false;
    frames += n;
  }
  js << "]\n}\n";
  io::atomicWriteFile((fs::path(out_dir) / "report.json").string(), js.str());
  if (a.json)
    std::cout << js.str();
  else
    std::cout << "report: " << maps << " maps exported and drawn, " << frames << " local-window frames drawn; "
              << (fs::path(out_dir) / "report.json").string() << "\n";
  return maps ? 0 : 1;
}

#include "helimap/tools/tools.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/map_merger/map_merger.hpp"
#include "helimap/runtime/files.hpp"
#include "helimap/tools/image.hpp"
#include "helimap/tools/interchange.hpp"
#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace helimap::tools {

void writeMapCsv(const core::KdTree& t, std::ostream& out, bool include_free, int32_t threshold) {
  out << "x0,y0,z0,x1,y1,z1,occupancy\n";
  char line[200];
  t.forEachLeaf([&](const core::Leaf& l) {
    if (l.value == 0) return;
    if (l.value <= threshold && !include_free) return;
    std::snprintf(line, sizeof line, "%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d\n", l.box.lo.x(), l.box.lo.y(), l.box.lo.z(),
                  l.box.hi.x(), l.box.hi.y(), l.box.hi.z(), l.value);
    out << line;
  });
}

void writeMapCsvFile(const core::KdTree& t, const std::string& path, bool include_free) {
  std::ostringstream s;
  writeMapCsv(t, s, include_free);
  runtime::atomicWriteFile(path, s.str());
}

core::KdTree loadAnyMap(const std::string& path) {
  std::optional<std::vector<uint8_t>> b;
  try {
    b = runtime::readFile(path);
  } catch (const std::exception& e) {
    throw std::runtime_error(e.what());
  }
  if (!b) throw std::runtime_error(path + ": no such file");
  try {
    if (b->size() >= 8 && std::memcmp(b->data(), "HELIMAPS", 8) == 0) {
      core::KdTreeOptions o;
      return map_merger::decodeShared(*b, o).map.shared();
    }
    return core::decodeMap(*b).tree;
  } catch (const core::MapFormatError& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

std::string postProcessMission(const std::string& out_dir, const std::vector<int>& vehicles, const std::string& world_path,
                               const std::string& flight_pattern) {
  namespace fs = std::filesystem;
  core::World world;
  const bool have_world = !world_path.empty() && fs::exists(world_path);
  if (have_world) world = config::loadWorld(world_path);
  std::vector<Path> paths;
  static const Rgb colors[] = {{230, 30, 120}, {255, 120, 0}, {0, 160, 160}, {120, 60, 200}};
  if (!flight_pattern.empty())
    for (int v : vehicles) {
      std::string f = flight_pattern;
      const auto p = f.find("{vehicle}");
      if (p != std::string::npos) f.replace(p, 9, std::to_string(v));
      if (!fs::exists(f)) continue;
      Path path;
      path.label = "HELI " + std::to_string(v);
      path.color = colors[(v - 1) % 4];
      for (const auto& s : core::simulateFlight(config::loadFlightPlan(f).plan, 10)) path.points.push_back(s.pose.position);
      paths.push_back(path);
    }
  auto picture = [&](const core::KdTree& t, const std::string& name, const std::string& title, const std::vector<Path>& ps) {
    RenderOptions o;
    o.region = {core::Vec3(-75, -75, -1000), core::Vec3(75, 75, 1000)};
    o.px_per_m = 5;
    o.title = title;
    o.world = have_world ? &world : nullptr;
    o.paths = ps;
    renderTopDown(t, o).writePng((fs::path(out_dir) / (name + ".png")).string());
    // a horizontal slice at the flights' height (9-10 m above the ground)
    o.region.lo.z() = -10.5;
    o.region.hi.z() = -8.5;
    o.title = title + " - SLICE 8.5-10.5 M";
    renderTopDown(t, o).writePng((fs::path(out_dir) / (name + "_slice_9m.png")).string());
  };
  std::ostringstream js;
  js << "  \"maps\": [\n";
  bool first = true;
  auto one = [&](const std::string& name, const std::string& file) {
    if (!fs::exists(file)) return;
    const core::KdTree t = loadAnyMap(file);
    writeMapCsvFile(t, (fs::path(out_dir) / (name + ".csv")).string(), false);
    writePly(t, (fs::path(out_dir) / (name + ".ply")).string(), true);
    writeBt(t, (fs::path(out_dir) / (name + ".bt")).string());
    std::vector<Path> ps;
    if (name == "shared") {
      ps = paths;
    } else {
      for (const auto& p : paths)
        if (p.label == "HELI " + name.substr(7)) ps.push_back(p);
    }
    std::string title = name == "shared" ? "SHARED MAP OF ALL HELICOPTERS" : "GLOBAL MAP OF HELICOPTER " + name.substr(7);
    picture(t, name, title, ps);
    size_t occ = 0, freec = 0;
    t.forEachLeaf([&](const core::Leaf& l) { (l.value > 0 ? occ : (l.value < 0 ? freec : occ)) += (l.value != 0); });
    js << (first ? "" : ",\n") << "    {\"map\": \"" << name << "\", \"file\": \"" << file << "\", \"leaves\": " << t.leafCount()
       << ", \"nodes\": " << t.nodeCount() << ", \"memory_bytes\": " << t.memoryBytes() << ", \"occupied_leaves\": " << occ
       << ", \"free_leaves\": " << freec << "}";
    first = false;
  };
  for (int v : vehicles) one("vehicle" + std::to_string(v), (fs::path(out_dir) / "state" / ("vehicle" + std::to_string(v) + ".hmap")).string());
  one("shared", (fs::path(out_dir) / "state" / "shared.hmap").string());
  js << "\n  ]\n";
  return js.str();
}

}  // namespace helimap::tools

#include "helimap/tools/tools.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/map_merger/map_merger.hpp"
#include "helimap/runtime/files.hpp"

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

std::string postProcessMission(const std::string& out_dir, const std::vector<int>& vehicles) {
  namespace fs = std::filesystem;
  std::ostringstream js;
  js << "  \"maps\": [\n";
  bool first = true;
  auto one = [&](const std::string& name, const std::string& file) {
    if (!fs::exists(file)) return;
    const core::KdTree t = loadAnyMap(file);
    writeMapCsvFile(t, (fs::path(out_dir) / (name + ".csv")).string(), false);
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

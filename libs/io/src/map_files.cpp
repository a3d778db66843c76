#include "helimap/io/map_files.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/io/files.hpp"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace helimap::io {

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
  io::atomicWriteFile(path, s.str());
}

core::KdTree loadAnyMap(const std::string& path) {
  std::optional<std::vector<uint8_t>> b;
  try {
    b = io::readFile(path);
  } catch (const std::exception& e) {
    throw std::runtime_error(e.what());
  }
  if (!b) throw std::runtime_error(path + ": no such file");
  try {
    if (b->size() >= 8 && std::memcmp(b->data(), "HELIMAPS", 8) == 0) {
      core::KdTreeOptions o;
      return core::decodeShared(*b, o).map.shared();
    }
    return core::decodeMap(*b).tree;
  } catch (const core::MapFormatError& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
}

}  // namespace helimap::io

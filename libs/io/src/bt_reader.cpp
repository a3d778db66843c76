#include "helimap/io/bt_reader.hpp"

#include "helimap/io/files.hpp"

#include <cmath>
#include <cstring>
#include <functional>
#include <optional>
#include <sstream>

namespace helimap::io {

BtMap readBt(const std::string& path, size_t max_bytes) {
  std::optional<std::vector<uint8_t>> bytes;
  try {
    bytes = readFile(path, max_bytes);
  } catch (const std::exception& e) {
    throw BtFormatError(e.what());
  }
  if (!bytes) throw BtFormatError(path + ": no such file");
  return parseBt(*bytes, path);
}

BtMap parseBt(std::span<const uint8_t> b, const std::string& path) {
  size_t pos = 0;
  auto line = [&]() -> std::string {
    std::string s;
    while (pos < b.size() && b[pos] != '\n') {
      s.push_back(static_cast<char>(b[pos++]));
      if (s.size() > 256) throw BtFormatError(path + ": header line too long");
    }
    if (pos >= b.size()) throw BtFormatError(path + ": truncated header");
    ++pos;
    return s;
  };
  std::string l = line();
  if (l.rfind("# Octomap OcTree binary file", 0) != 0) throw BtFormatError(path + ": not an OctoMap binary (.bt) file");
  BtMap m;
  bool have_id = false, have_res = false;
  for (int n = 0; n < 32; ++n) {
    l = line();
    if (!l.empty() && l[0] == '#') continue;
    std::istringstream ls(l);
    std::string key;
    ls >> key;
    if (key == "id") {
      std::string id;
      ls >> id;
      if (id != "OcTree") throw BtFormatError(path + ": tree id '" + id + "' is not OcTree");
      have_id = true;
    } else if (key == "res") {
      ls >> m.resolution;
      // OctoMap's resolutions are centimetres to a few metres; beyond 10 m no importer's tree (a
      // 256 x 256 x 64 m root) can hold one cell (found by fuzzing: the tree refused its options)
      if (!ls || !std::isfinite(m.resolution) || m.resolution <= 1e-4 || m.resolution > 10)
        throw BtFormatError(path + ": bad resolution in the header (expected (0.0001, 10] m)");
      have_res = true;
    } else if (key == "size") {
      // informational; the tree is checked against the data itself
    } else if (key == "data") {
      if (!have_id || !have_res) throw BtFormatError(path + ": 'data' before 'id' and 'res'");
      // recursive descent, bounded depth 16 (OctoMap's tree depth)
      const double half = m.resolution * 32768.0;
      std::function<void(const core::Box&, int)> node = [&](const core::Box& box, int depth) {
        if (b.size() - pos < 2) throw BtFormatError(path + ": tree data truncated");
        const uint8_t lo = b[pos], hi = b[pos + 1];
        pos += 2;
        std::vector<std::pair<int, core::Box>> inner;
        for (int i = 0; i < 8; ++i) {
          const uint8_t byte = i < 4 ? lo : hi;
          const int j = i % 4;
          const bool b0 = (byte >> (2 * j)) & 1, b1 = (byte >> (2 * j + 1)) & 1;
          if (!b0 && !b1) continue;  // unknown
          core::Box c = box;
          const core::Vec3 mid = box.center();
          for (int a = 0; a < 3; ++a) {
            if (i & (1 << a))
              c.lo[a] = mid[a];
            else
              c.hi[a] = mid[a];
          }
          if (b0 && b1) {
            if (depth + 1 >= 16) throw BtFormatError(path + ": tree deeper than 16 levels");
            inner.emplace_back(i, c);
          } else {
            m.leaves.push_back({c, b1 && !b0});
          }
        }
        for (const auto& [i, c] : inner) node(c, depth + 1);
      };
      node({core::Vec3::Constant(-half), core::Vec3::Constant(half)}, 0);
      if (pos != b.size())
        throw BtFormatError(path + ": " + std::to_string(b.size() - pos) + " trailing bytes after the tree");
      return m;
    } else {
      throw BtFormatError(path + ": unknown header line '" + l.substr(0, 40) + "'");
    }
  }
  throw BtFormatError(path + ": no 'data' line in the header");
}

size_t importBt(const BtMap& bt, core::KdTree& into, int32_t occ_value, int32_t free_value, size_t max_leaves) {
  // at worst every face of a leaf is cut into minimum cells: a bound on the leaves it can make
  const double cell = into.options().min_cell_size_m;
  double bound = static_cast<double>(into.leafCount());
  for (const auto& l : bt.leaves) {
    const core::Vec3 e = (l.box.hi - l.box.lo).cwiseMax(cell) / cell;
    bound += 2 * (e.x() * e.y() + e.y() * e.z() + e.x() * e.z()) + 1;
  }
  if (bound > static_cast<double>(max_leaves))
    throw BtFormatError("importing " + std::to_string(bt.leaves.size()) + " leaves of " +
                        std::to_string(bt.resolution) + " m into a tree of " + std::to_string(cell) +
                        " m cells could make up to " + std::to_string(static_cast<uint64_t>(bound)) +
                        " leaves, more than " + std::to_string(max_leaves) +
                        " (a larger minimum cell, or a smaller map)");
  size_t n = 0;
  for (const auto& l : bt.leaves)
    n += into.addBox(l.box, l.occupied ? occ_value : free_value, core::AddMode::kSet) ? 1 : 0;
  into.conglomerate();
  return n;
}

}  // namespace helimap::io

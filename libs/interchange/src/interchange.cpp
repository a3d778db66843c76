#include "helimap/interchange/interchange.hpp"

#include "helimap/io/colour.hpp"
#include "helimap/io/files.hpp"

#include <octomap/OcTree.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>

namespace helimap::interchange {

void writePly(const core::KdTree& t, const std::string& path, bool boxes, int32_t thr) {
  std::vector<core::Leaf> occ;
  t.forEachLeaf([&](const core::Leaf& l) {
    if (l.value > thr) occ.push_back(l);
  });
  double zmin = 0, zmax = 1;
  for (const auto& l : occ) {
    zmin = std::min(zmin, -l.box.hi.z());
    zmax = std::max(zmax, -l.box.lo.z());
  }
  std::ostringstream o;
  o << "ply\nformat ascii 1.0\ncomment helimap occupied leaves, NED metres (x north, y east, z down)\n";
  o << "element vertex " << occ.size() * (boxes ? 8 : 1) << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (boxes) o << "element face " << occ.size() * 6 << "\nproperty list uchar int vertex_indices\n";
  o << "end_header\n";
  char line[160];
  for (const auto& l : occ) {
    const io::Rgb c = io::ramp((-l.box.center().z() - zmin) / std::max(1e-9, zmax - zmin));
    if (!boxes) {
      const core::Vec3 p = l.box.center();
      std::snprintf(line, sizeof line, "%.3f %.3f %.3f %u %u %u\n", p.x(), p.y(), p.z(), c.r, c.g, c.b);
      o << line;
      continue;
    }
    for (int k = 0; k < 8; ++k) {
      const double x = (k & 1) ? l.box.hi.x() : l.box.lo.x(), y = (k & 2) ? l.box.hi.y() : l.box.lo.y(),
                   z = (k & 4) ? l.box.hi.z() : l.box.lo.z();
      std::snprintf(line, sizeof line, "%.3f %.3f %.3f %u %u %u\n", x, y, z, c.r, c.g, c.b);
      o << line;
    }
  }
  if (boxes) {
    static const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (size_t i = 0; i < occ.size(); ++i)
      for (const auto& f : faces)
        o << "4 " << i * 8 + f[0] << " " << i * 8 + f[1] << " " << i * 8 + f[2] << " " << i * 8 + f[3] << "\n";
  }
  io::atomicWriteFile(path, o.str());
}

void writeBt(const core::KdTree& t, const std::string& path, double res, size_t max_voxels) {
  if (res <= 0) res = t.options().min_cell_size_m;
  octomap::OcTree ot(res);
  size_t voxels = 0;
  t.forEachLeaf([&](const core::Leaf& l) {
    if (l.value == 0) return;
    const bool occ = l.value > 0;
    // OctoMap voxels whose centres lie in the leaf
    int a[3], b[3];
    for (int i = 0; i < 3; ++i) {
      a[i] = static_cast<int>(std::ceil(l.box.lo[i] / res - 0.5));
      b[i] = static_cast<int>(std::ceil(l.box.hi[i] / res - 0.5));
    }
    for (int x = a[0]; x < b[0]; ++x)
      for (int y = a[1]; y < b[1]; ++y)
        for (int z = a[2]; z < b[2]; ++z) {
          if (++voxels > max_voxels)
            throw std::runtime_error("writeBt: more than " + std::to_string(max_voxels) + " voxels");
          const octomap::point3d p(float((x + 0.5) * res), float((y + 0.5) * res), float((z + 0.5) * res));
          octomap::OcTreeKey k;
          if (!ot.coordToKeyChecked(p, k))
            throw std::runtime_error("writeBt: a leaf lies outside OctoMap's ±2^15 * res range");
          ot.setNodeValue(k, occ ? ot.getClampingThresMaxLog() : ot.getClampingThresMinLog(), true);
        }
  });
  ot.updateInnerOccupancy();
  ot.prune();
  if (!ot.writeBinary(path)) throw std::runtime_error("cannot write '" + path + "'");
}

BtMap readBt(const std::string& path, size_t max_bytes) {
  std::optional<std::vector<uint8_t>> bytes;
  try {
    bytes = io::readFile(path, max_bytes);
  } catch (const std::exception& e) {
    throw BtFormatError(e.what());
  }
  if (!bytes) throw BtFormatError(path + ": no such file");
  const auto& b = *bytes;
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
      if (!ls || !std::isfinite(m.resolution) || m.resolution <= 1e-4 || m.resolution > 1e3)
        throw BtFormatError(path + ": bad resolution in the header");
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

size_t importBt(const BtMap& bt, core::KdTree& into, int32_t occ_value, int32_t free_value) {
  size_t n = 0;
  for (const auto& l : bt.leaves)
    n += into.addBox(l.box, l.occupied ? occ_value : free_value, core::AddMode::kSet) ? 1 : 0;
  into.conglomerate();
  return n;
}

}  // namespace helimap::interchange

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
  // through a stream, so that it is written atomically as every output
  std::ostringstream bt;
  if (!ot.writeBinaryConst(bt)) throw std::runtime_error("OctoMap cannot encode '" + path + "'");
  io::atomicWriteFile(path, bt.str());
}

}  // namespace helimap::interchange

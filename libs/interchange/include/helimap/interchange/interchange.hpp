// 3D interchange: PLY for MeshLab / CloudCompare, OctoMap .bt for octovis and
// the ROS OctoMap tools, and .bt import as an a-priori map.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace helimap::interchange {

// Occupied leaves as coloured boxes (8 vertices, 6 quads each) or as coloured
// points at their centres (colour = height above ground).
void writePly(const core::KdTree& t, const std::string& path, bool boxes, int32_t threshold = 0);

// OctoMap binary (.bt) at resolution `res_m` (default: the map's min cell):
// occupied and free leaves, written by liboctomap. Leaves are resampled onto
// OctoMap's voxels at their centres; max_voxels bounds the work.
void writeBt(const core::KdTree& t, const std::string& path, double res_m = 0, size_t max_voxels = 50'000'000);

struct BtLeaf {
  core::Box box;
  bool occupied;
};
struct BtMap {
  double resolution = 0;
  std::vector<BtLeaf> leaves;
};
class BtFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// Reads a .bt with our own validating parser (header, resolution, the binary
// tree checked against the file length and OctoMap's depth limit of 16) and
// never hands a hostile file to anything else. Memory is bounded by the file
// size. Throws BtFormatError naming what is wrong.
BtMap readBt(const std::string& path, size_t max_bytes = size_t(1) << 30);
// Adds a .bt as an a-priori map: occupied leaves get occ_value, free leaves free_value.
size_t importBt(const BtMap& bt, core::KdTree& into, int32_t occ_value = 3476, int32_t free_value = -1992);

}  // namespace helimap::interchange

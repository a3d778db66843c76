// 3D interchange: PLY for MeshLab / CloudCompare, OctoMap .bt for octovis and
// the ROS OctoMap tools, and .bt import as an a-priori map.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/io/bt_reader.hpp"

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

// Reading .bt files (our own validating parser, no liboctomap) lives in
// libs/io (helimap/io/bt_reader.hpp), so processes can load an OctoMap prior.
using io::BtFormatError;
using io::BtMap;
using io::importBt;
using io::readBt;

}  // namespace helimap::interchange

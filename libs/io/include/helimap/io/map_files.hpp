// Saved maps: loading a vehicle or shared map file, and the export CSV
// (docs/formats.md, "Map export CSV").
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <ostream>
#include <string>
#include <vector>

namespace helimap::io {

// "x0,y0,z0,x1,y1,z1,occupancy": one leaf per row, NED metres, corner 0 <
// corner 1. Occupied leaves (value > threshold) always; others when
// include_free (unknown leaves, value == 0, never).
void writeMapCsv(const core::KdTree& t, std::ostream& out, bool include_free = false, int32_t threshold = 0);
void writeMapCsvFile(const core::KdTree& t, const std::string& path, bool include_free = false);

// Loads a vehicle map (.hmap) or the shared map (shared.hmap, its shared tree).
// Throws std::runtime_error naming the file and what is wrong.
core::KdTree loadAnyMap(const std::string& path);

}  // namespace helimap::io

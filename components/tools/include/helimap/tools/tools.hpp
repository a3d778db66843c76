// Tools over saved maps: the export CSV (DESIGN.md §4.6), loading saved files,
// and the mission's post-processing (exports, pictures, summary figures).
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <ostream>
#include <string>
#include <vector>

namespace helimap::tools {

// "x0,y0,z0,x1,y1,z1,occupancy": one leaf per row, NED metres, corner 0 <
// corner 1. Occupied leaves (value > threshold) always; others when
// include_free (unknown leaves, value == 0, never).
void writeMapCsv(const core::KdTree& t, std::ostream& out, bool include_free = false, int32_t threshold = 0);
void writeMapCsvFile(const core::KdTree& t, const std::string& path, bool include_free = false);

// Loads a vehicle map (.hmap) or the shared map (shared.hmap, its shared tree).
// Throws std::runtime_error naming the file and what is wrong.
core::KdTree loadAnyMap(const std::string& path);

// After a mission: out/state/*.hmap -> out/*.csv (+ pictures); returns the
// "maps" member of summary.json.
// world / flight_pattern ("...heli{vehicle}.yaml") are optional: outlines and
// flight paths on the pictures.
std::string postProcessMission(const std::string& out_dir, const std::vector<int>& vehicles,
                               const std::string& world = {}, const std::string& flight_pattern = {});

}  // namespace helimap::tools

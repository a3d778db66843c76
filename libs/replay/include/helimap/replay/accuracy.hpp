// Accuracy against ground truth: the cells of a lattice that the true beams
// of a simulated capture crossed, scored against a map's occupancy, and
// OctoMap's occupancy on the same samples for comparison (docs/accuracy.md).
//
// The evaluator: a lattice of `resolution` m cubes anchored at the origin; a
// cell is truly occupied when it touches a surface of the world (a building
// or the ground). Only cells some true beam crossed are scored (what no beam
// reached cannot be known). Over them: a ghost is a cell the map calls
// occupied that touches nothing; a miss a cell that touches a surface the map
// does not call occupied. Hit cells are the cells holding a true end point
// (where a beam really ended): their recall is how much of what was seen the
// map kept.
#pragma once

#include "helimap/core/protocol.hpp"
#include "helimap/core/world.hpp"
#include "helimap/replay/capture.hpp"
#include "helimap/replay/replay.hpp"

#include <cstdint>
#include <functional>
#include <memory>
#include <unordered_set>
#include <vector>

namespace helimap::replay {

struct AccuracyScore {
  size_t crossed = 0;  // cells scored
  size_t tp = 0, ghosts = 0, misses = 0;
  // ghosts by how far the nearest surface is: within one cell (the cell in
  // front of a wall, range noise), within two, farther (returns in open space)
  size_t ghosts_adjacent = 0, ghosts_near = 0, ghosts_far = 0;
  double precision = 0, recall = 0, f1 = 0;
  size_t hit_cells = 0, hit_found = 0;  // cells holding a true end point; of them called occupied
  double hit_recall = 0;
};

enum class CellMark : uint8_t { kFound, kGhost, kMissed };
struct MarkedCell {
  core::Box box;
  CellMark mark;
};

using OccupancyFn = std::function<bool(const core::Vec3&)>;

class GroundTruth {
 public:
  // The true sensor pose of each sample is the true body pose interpolated at
  // the sample's slot, composed with the calibration's mount.
  GroundTruth(const Capture& cap, const core::World& world, const core::LaserCalibration& cal, double max_range_m,
              double resolution_m);
  // occupied(p): whether the map calls the point occupied (p is a cell's centre).
  // marks: the ghosts, the misses and the found cells, for a picture.
  [[nodiscard]] AccuracyScore score(const OccupancyFn& occupied, std::vector<MarkedCell>* marks = nullptr) const;
  [[nodiscard]] double resolution() const { return res_; }
  // the world scored against: as it is at the capture's end
  [[nodiscard]] const core::World& world() const { return world_; }

 private:
  [[nodiscard]] core::Box cell(uint64_t key) const;
  core::World world_;  // as it is at the capture's end
  double res_;
  std::unordered_set<uint64_t> crossed_, hit_;
};

// OctoMap (OcTree at `resolution_m`, insertRay per sample: the per-beam rule,
// its most precise; a no-return or a return at maximum range clears the ray
// without a hit) on the samples as helimap's driver reads them from the
// capture: the same parser, plausibility filter and interpolated nav poses.
// Returns the occupancy query; leaves (when given) gets the tree's leaf count.
// free_inside_m3 (when given, with `inside`): the volume of free leaves whose centre `inside` holds.
OccupancyFn octomapOccupancy(const Capture& cap, const core::LaserCalibration& cal, double resolution_m,
                             size_t* leaves = nullptr, const std::function<bool(const core::Vec3&)>& inside = {},
                             double* free_inside_m3 = nullptr);

// helimap's replay and OctoMap on one capture at one resolution, scored.
struct Comparison {
  double resolution_m = 0;
  AccuracyScore helimap, octomap;
  size_t helimap_leaves = 0, octomap_leaves = 0;
  // free space inside a building (above the ground): carved through walls, never scored (no true beam
  // enters a building), but a planner would fly into it
  double helimap_free_inside_m3 = 0, octomap_free_inside_m3 = 0;
  double helimap_s = 0, octomap_s = 0;  // wall time of each map's building
  Summary replay;
  std::vector<MarkedCell> helimap_marks, octomap_marks;  // with want_marks
};
// opt at this resolution: the local map's cell and the tree's minimum cell
// set to resolution_m, the window's extent kept (dims scaled). The capture
// holds PIC ASCII lines.
Comparison compare(const Options& opt, const Capture& cap, const core::World& world, const core::LaserCalibration& cal,
                   double max_range_m, double resolution_m, bool want_marks = false);

}  // namespace helimap::replay

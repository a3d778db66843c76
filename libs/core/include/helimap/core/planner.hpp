// Path planning on the global map (thesis §9.2): A* over a grid derived from
// the kd-tree's leaves, through known-free space with a clearance margin.
// Frame: NED metres. The grid spans the start/goal box plus `margin_box_m`.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <optional>
#include <vector>

namespace helimap::core {

struct PlanOptions {
  double resolution_m = 1.0;       // planning grid cell
  double clearance_m = 1.0;        // keep this far from occupied cells
  bool unknown_is_free = false;    // false: unknown space is blocked
  double margin_box_m = 20.0;      // search box around start and goal
  double start_free_radius_m = 0;  // cells this close to the start count as free (the vehicle is there)
  double vertical_margin_m = -1;
  // > 0: an occupied cell within this far above or below the search box blocks
  // its whole column (a laser maps walls in a band; plan at the flight's
  // altitude without slipping through a wall above or below the band)
  double obstacle_band_m = 0;      // ... its vertical margin (< 0: margin_box_m); small: plan at the flight's altitude
  int32_t occupied_threshold = 0;  // value > threshold is an obstacle
  size_t max_cells = 20'000'000;   // refuse larger grids
};

struct Plan {
  std::vector<Vec3> waypoints;  // start ... goal, line-of-sight simplified
  double length_m = 0;
  size_t expanded = 0;
};

// nullopt when no path exists (or start/goal are blocked); throws
// std::invalid_argument for bad options or a grid larger than max_cells.
std::optional<Plan> planPath(const KdTree& map, const Vec3& start, const Vec3& goal, const PlanOptions& opt);

}  // namespace helimap::core

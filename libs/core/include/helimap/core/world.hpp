// The simulated world (docs/formats.md): a ground plane and box buildings
// standing on it, rotated about the vertical. Exact ray casting; ground truth
// for the evaluator. NED metres; yaw from north towards east.
#pragma once

#include "helimap/core/geometry.hpp"

#include <optional>
#include <string>
#include <vector>

namespace helimap::core {

struct Building {
  std::string name;
  double center_n = 0, center_e = 0;
  double length = 10, width = 10, height = 10;  // length along yaw
  double yaw_rad = 0;
};

struct World {
  double ground_down = 0.0;
  std::vector<Building> buildings;

  // Distance along the unit direction to the first surface within max_range.
  [[nodiscard]] std::optional<double> raycast(const Vec3& origin, const Vec3& dir_unit, double max_range) const;
  // True when the box touches a building or the ground surface.
  [[nodiscard]] bool touches(const Box& b) const;
  // Inside a building's volume or below ground.
  [[nodiscard]] bool solid(const Vec3& p) const;
  // Bounding box of all buildings (xy), ground to the tallest roof.
  [[nodiscard]] Box bounds() const;
  void validate() const;  // throws std::invalid_argument naming the building
};

}  // namespace helimap::core

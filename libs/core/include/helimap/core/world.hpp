// The simulated world (docs/formats.md): a ground plane and box buildings
// standing on it, rotated about the vertical. Exact ray casting; ground truth
// for the evaluator. NED metres; yaw from north towards east.
#pragma once

#include "helimap/core/geometry.hpp"

#include <cmath>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace helimap::core {

struct Building {
  std::string name;
  double center_n = 0, center_e = 0;
  double length = 10, width = 10, height = 10;  // length along yaw
  double yaw_rad = 0;
  double base = 0;  // underside above the ground (0: stands on it; > 0: an overhang, a wire, a canopy)
  // mission time (s) during which it is there (a parked vehicle that drives off)
  double present_from_s = -std::numeric_limits<double>::infinity();
  double present_until_s = std::numeric_limits<double>::infinity();
  [[nodiscard]] bool presentAt(double t_s) const {
    return std::isnan(t_s) || (t_s >= present_from_s && t_s < present_until_s);
  }
  [[nodiscard]] double top(double ground_down) const { return ground_down - base - height; }
  [[nodiscard]] double bottom(double ground_down) const { return ground_down - base; }
};

struct World {
  double ground_down = 0.0;
  std::vector<Building> buildings;

  // Distance along the unit direction to the first surface within max_range,
  // at mission time t_s (NaN: every building, whatever its presence).
  [[nodiscard]] std::optional<double> raycast(const Vec3& origin, const Vec3& dir_unit, double max_range,
                                              double t_s = std::numeric_limits<double>::quiet_NaN()) const;
  // The world as it is at mission time t_s: the buildings present then.
  [[nodiscard]] World at(double t_s) const;
  [[nodiscard]] bool timed() const;  // some building comes or goes
  // True when the box touches a building or the ground surface.
  [[nodiscard]] bool touches(const Box& b) const;
  // Inside a building's volume or below ground.
  [[nodiscard]] bool solid(const Vec3& p) const;
  // Bounding box of all buildings (xy), ground to the tallest roof.
  [[nodiscard]] Box bounds() const;
  void validate() const;  // throws std::invalid_argument naming the building
};

}  // namespace helimap::core

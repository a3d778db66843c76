// describe() for the core's option structs, and loaders for the external
// formats that are lists (world, flight plan) — all with errors that name the
// file, the key and what was expected.
#pragma once

#include "helimap/config/schema.hpp"
#include "helimap/core/flight.hpp"
#include "helimap/core/kd_tree.hpp"
#include "helimap/core/local_map.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/position_fix.hpp"
#include "helimap/core/protocol.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/core/world.hpp"

namespace helimap::config {

void describe(Schema& s, core::LocalMapOptions& o);
void describe(Schema& s, core::SensorLimits& o);
void describe(Schema& s, core::KdTreeOptions& o);
void describe(Schema& s, core::ScanFilterOptions& o);
void describe(Schema& s, core::NavNoise& o);
void describe(Schema& s, core::PositionFixerOptions& o);
void describe(Schema& s, core::FixFusionOptions& o);
// pose_uncertainty and max_position_sigma_m of a local stage
void describePoseUncertainty(Schema& s, core::PoseUncertainty& rule,
                             double& max_sigma_m);  // without the dropout list (see loadFlightPlan)

// Laser calibration YAML (docs/formats.md): keys ending in _deg and anything
// under `generated:` are ignored with a warning; other unknown keys are errors.
core::LaserCalibration loadCalibration(const std::string& path, std::vector<std::string>* warnings = nullptr);
core::World loadWorld(const std::string& path);
// Flight plan YAML (docs/formats.md): start, steps, optional nav_noise.
struct FlightFile {
  core::FlightPlan plan;
  core::NavNoise noise;
};
FlightFile loadFlightPlan(const std::string& path);

}  // namespace helimap::config

// A simulated mission straight into one vehicle's mapping pipeline, in one
// process and in mission time (no DDS, no clock, no threads): the flight plan
// flown at nav_rate_hz, the laser simulated sample by sample at its own rate
// on the true pose, batches of `batch` samples integrated with the pose
// interpolated at each sample's stamp (the code the local and global mappers
// run: core::VehicleMapper). Deterministic for given options.
//
// helimap-thesis runs it for the thesis' §8.2 table and Figures 8-3, 8-5 to
// 8-11 (docs/thesis-reproduction.md), and the thesis tests check what those
// figures show.
#pragma once

#include "helimap/core/flight.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/core/world.hpp"

#include <cstdint>
#include <functional>
#include <optional>

namespace helimap::replay {

struct SimulatedMission {
  core::LocalStageOptions local;
  core::GlobalStageOptions global;
  core::RangefinderModel laser;  // its calibration gives the rate, the angles and the range counts
  size_t batch = 25;             // samples per local update (the thesis: 25, 20 Hz at 500 Hz)
  double nav_rate_hz = 100;
  // When set, the mapper gets the nav estimate (core::addNavError of the true flight, with its
  // position sigma); the laser always samples the world from the true pose.
  std::optional<core::NavNoise> nav_noise;
};

// After each batch: the mission time, the true body pose and the mapper.
struct SimulatedStep {
  double t_s = 0;
  core::Pose body;
  const core::VehicleMapper& mapper;
};

struct SimulatedSummary {
  double mission_s = 0;
  uint64_t samples = 0, batches = 0, windows = 0;
  double local_cpu_s = 0;    // integrating samples into the local map
  double global_cpu_s = 0;   // adding windows to the kd-tree and conglomerating it
  double max_window_ms = 0;  // the longest single global update (adds + conglomeration)
};

// Throws std::invalid_argument for an empty flight or batch 0.
// at_end: once, after the last batch (the mapper as the mission leaves it).
SimulatedSummary simulateMission(const SimulatedMission& m, const core::World& world, const core::FlightPlan& plan,
                                 const std::function<void(const SimulatedStep&)>& after_batch = {},
                                 const std::function<void(const SimulatedStep&)>& at_end = {});

}  // namespace helimap::replay

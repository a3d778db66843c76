// The thesis' scanning laser rangefinder (chapter 2) as a simulator: 500 Hz,
// a servo sweeping ±80° along a triangle at 2 sweeps/s, range and angle
// counts, a maximum range that is a parameter (65 ft overcast, 45 ft in sun),
// Gaussian range noise, spurious short returns and dropouts. Its output is
// what the PIC sends, so simulated and real data go through the same driver.
// Also a generic 3D lidar (N beams x M azimuths) for scale tests.
#pragma once

#include "helimap/core/flight.hpp"
#include "helimap/core/protocol.hpp"
#include "helimap/core/world.hpp"

#include <random>
#include <vector>

namespace helimap::core {

struct RangefinderModel {
  LaserCalibration cal;
  double sweep_half_angle_rad = 80.0 * M_PI / 180.0;
  double max_range_m = 19.812;  // physical reach for this run (65 ft; 13.7 m in sun)
  double range_sigma_m = 0.05;
  double spurious_prob = 0.002;  // a return from nowhere, shorter than the truth
  double dropout_prob = 0.01;    // no return although a surface is in range
  uint64_t seed = 7;
};

struct SimSample {
  uint64_t index;  // sample slot since the start (t = index / rate)
  bool no_return;
  uint8_t angle_count;
  uint16_t range_count;
  double true_azimuth_rad;  // servo angle before quantisation
  double true_range_m;      // NaN when nothing in range
};

class RangefinderSim {
 public:
  RangefinderSim(const RangefinderModel& m, const World& world);
  // Servo angle at slot i (triangle, starting at -half angle).
  [[nodiscard]] double servoAngle(uint64_t i) const;
  // The sample at slot i with the body pose at that instant.
  SimSample sample(uint64_t i, const Pose& body_pose);
  [[nodiscard]] Pose mountPose() const;  // sensor -> body

 private:
  RangefinderModel m_;
  const World& world_;
  std::mt19937_64 rng_;
};

struct LidarModel {
  int beams = 16;
  int azimuths = 360;
  double min_elevation_rad = -15 * M_PI / 180, max_elevation_rad = 15 * M_PI / 180;
  double max_range_m = 40;
  double range_sigma_m = 0.02;
};

struct LidarPoint {
  double azimuth_rad, elevation_rad, range_m;
  bool no_return;
};

// One full revolution from the sensor pose.
std::vector<LidarPoint> lidarScan(const LidarModel& m, const World& w, const Pose& sensor_pose, std::mt19937_64& rng);

}  // namespace helimap::core

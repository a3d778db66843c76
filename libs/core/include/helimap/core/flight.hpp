// Flight simulation: a flight plan (take-off, waypoints with speeds, hover,
// orbit, landing) flown by a point-mass with limited speed and acceleration;
// roll and pitch follow the accelerations (a helicopter tilts its rotor disc
// to accelerate). True poses at `rate_hz`; the nav estimate adds white noise
// and, during GPS dropouts, a random-walk drift (thesis §3.4).
// NED metres, radians, ns. Deterministic for a given seed.
#pragma once

#include <cmath>

#include "helimap/core/geometry.hpp"

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace helimap::core {

struct FlightStep {
  enum class Kind { kTakeoff, kWaypoint, kHover, kOrbit, kLand };
  Kind kind = Kind::kWaypoint;
  Vec3 target = Vec3::Zero();  // waypoint (NED), take-off: altitude in target.z (down < 0)
  double speed_mps = 5.0;
  double duration_s = 0;       // hover
  Vec3 center = Vec3::Zero();  // orbit centre (z ignored: current altitude)
  double radius_m = 10;
  double turns = 1;
  bool clockwise = true;
};

struct FlightPlan {
  Vec3 start = Vec3::Zero();  // on the ground
  double ground_down = NAN;   // the ground the flight never goes below (NaN: start's z)
  double start_yaw_rad = 0;
  double max_accel_mps2 = 2.0;
  double max_yaw_rate_rps = 0.8;
  std::vector<FlightStep> steps;
  void validate() const;
};

struct NavNoise {
  double position_sigma_m = 0.05;
  double attitude_sigma_rad = 0.002;
  double drift_rate_mps = 0.3;  // random-walk rate during a dropout
  struct Dropout {
    double start_s, duration_s;
  };
  std::vector<Dropout> gps_dropouts;
  uint64_t seed = 1;
};

struct NavSample {
  int64_t stamp_ns;
  Pose pose;
  Vec3 velocity;
  bool degraded;
  double position_sigma_m = 0;  // the estimate's 1-sigma position uncertainty (addNavError)
};

// Flies the plan and returns the true trajectory sampled at rate_hz, from t=0
// to landing (or max_duration_s).
std::vector<NavSample> simulateFlight(const FlightPlan& plan, double rate_hz, double max_duration_s = 3600);

// Where each step of the plan ends (one point per step, in order: a take-off at its altitude, a
// waypoint at its target, a hover where it hovers, an orbit at the end of its arc, a landing on the ground).
std::vector<Vec3> stepEnds(const FlightPlan& plan);

// A trajectory that follows `traj` until t_ns (relative to its first sample),
// then flies `waypoints` from wherever it is at t_ns (at speed_mps, with the
// base plan's acceleration and yaw-rate limits) and hovers at the last one for
// hover_s. Deterministic: every process that splices the same route at the
// same t_ns gets the same trajectory (the nav source and the simulated laser).
std::vector<NavSample> spliceRoute(const std::vector<NavSample>& traj, int64_t t_ns, const std::vector<Vec3>& waypoints,
                                   double speed_mps, const FlightPlan& base, double rate_hz, double hover_s = 3600);

// The nav estimate of a true trajectory.
std::vector<NavSample> addNavError(const std::vector<NavSample>& truth, const NavNoise& noise);

}  // namespace helimap::core

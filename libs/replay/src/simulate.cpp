#include "helimap/replay/simulate.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>

namespace helimap::replay {

SimulatedSummary simulateMission(const SimulatedMission& m, const core::World& world, const core::FlightPlan& plan,
                                 const std::function<void(const SimulatedStep&)>& after_batch,
                                 const std::function<void(const SimulatedStep&)>& at_end) {
  if (m.batch == 0) throw std::invalid_argument("simulateMission: batch must be at least 1");
  const auto truth = core::simulateFlight(plan, m.nav_rate_hz);
  if (truth.size() < 2) throw std::invalid_argument("simulateMission: the flight plan gives no trajectory");
  const auto estimate = m.nav_noise ? core::addNavError(truth, *m.nav_noise) : truth;
  core::VehicleMapper mapper(m.local, m.global);
  core::RangefinderSim sim(m.laser, world);
  const core::Pose mount = sim.mountPose();
  const core::LaserCalibration& cal = m.laser.cal;
  core::SensorLimits lim;
  lim.min_range_m = cal.min_range_m;
  lim.max_range_m = cal.max_range_m;
  const double rate = cal.sample_rate_hz;
  const int64_t t_end = truth.back().stamp_ns;
  SimulatedSummary out;
  std::vector<core::TimedSample> batch;
  size_t next_pose = 0;
  core::Pose last_body = truth.front().pose;
  using Clock = std::chrono::steady_clock;
  for (uint64_t i = 0;; ++i) {
    const auto t_ns = static_cast<int64_t>(static_cast<double>(i) / rate * 1e9);
    if (t_ns > t_end) break;
    // the nav state up to (and one past) the sample's stamp, so it is interpolated, never extrapolated
    while (next_pose < truth.size() && (next_pose == 0 || truth[next_pose - 1].stamp_ns <= t_ns)) {
      const core::NavSample& e = estimate[next_pose];
      mapper.pushPose(core::StampedPose{e.stamp_ns, e.pose}, e.position_sigma_m, e.degraded);
      ++next_pose;
    }
    // the true body pose at t (linear between the 100 Hz truth samples)
    const auto k =
        static_cast<size_t>(std::upper_bound(truth.begin(), truth.end(), t_ns,
                                             [](int64_t t, const core::NavSample& s) { return t < s.stamp_ns; }) -
                            truth.begin());
    const core::NavSample& a = truth[k == 0 ? 0 : k - 1];
    const core::NavSample& b = truth[std::min(k, truth.size() - 1)];
    core::StampedPose body{t_ns, a.pose};
    if (b.stamp_ns > a.stamp_ns)
      body.pose = core::interpolate({a.stamp_ns, a.pose}, {b.stamp_ns, b.pose}, t_ns).value_or(a.pose);
    const core::SimSample s = sim.sample(i, body.pose);
    core::TimedSample ts;
    ts.stamp_ns = t_ns;
    ts.azimuth_rad = cal.angle(s.angle_count);
    ts.no_return = s.no_return;
    ts.range_m = s.no_return ? cal.max_range_m : cal.range(s.range_count);
    batch.push_back(ts);
    ++out.samples;
    const bool last = static_cast<int64_t>(static_cast<double>(i + 1) / rate * 1e9) > t_end;
    if (batch.size() < m.batch && !last) continue;
    const double g0 = mapper.global().stats().cpu_s;
    const uint64_t w0 = mapper.global().stats().windows;
    const auto c0 = Clock::now();
    mapper.integrate(batch, mount, lim);
    const double all = std::chrono::duration<double>(Clock::now() - c0).count();
    const double g = mapper.global().stats().cpu_s - g0;
    out.local_cpu_s += all - g;
    if (mapper.global().stats().windows > w0) out.max_window_ms = std::max(out.max_window_ms, g * 1e3);
    ++out.batches;
    batch.clear();
    out.mission_s = static_cast<double>(t_ns) * 1e-9;
    last_body = body.pose;
    if (after_batch) after_batch(SimulatedStep{out.mission_s, body.pose, mapper});
  }
  // as the mappers do when they stop: the window's outstanding cells into the global map, a conglomeration
  mapper.finish();
  if (at_end) at_end(SimulatedStep{out.mission_s, last_body, mapper});
  out.windows = mapper.global().stats().windows;
  out.global_cpu_s = mapper.global().stats().cpu_s;
  return out;
}

}  // namespace helimap::replay

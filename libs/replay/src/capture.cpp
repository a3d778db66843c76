#include "helimap/replay/capture.hpp"

#include "helimap/core/nav_log.hpp"

#include <algorithm>
#include <cstdio>

namespace helimap::replay {

Capture simulateCapture(const core::FlightPlan& plan, const core::NavNoise& noise, const core::World& world,
                        const core::RangefinderModel& model, bool binary, double nav_rate_hz, bool blocks) {
  Capture c;
  c.truth = core::simulateFlight(plan, nav_rate_hz);
  const auto est = core::addNavError(c.truth, noise);
  // the two quality columns only where the flight has a GPS dropout (a plain log otherwise)
  const bool quality = std::any_of(est.begin(), est.end(), [](const core::NavSample& s) { return s.degraded; });
  c.nav_csv = std::string(quality ? core::kNavLogQualityHeader : core::kNavLogHeader) + "\n";
  char line[256];
  for (const auto& s : est) {
    const core::Vec3 rpy = core::rpyFromRotation(s.pose.orientation.toRotationMatrix());
    int n = std::snprintf(line, sizeof line, "%.4f,%.4f,%.4f,%.4f,%.6f,%.6f,%.6f", s.stamp_ns * 1e-9,
                          s.pose.position.x(), s.pose.position.y(), s.pose.position.z(), rpy.x(), rpy.y(), rpy.z());
    if (quality) std::snprintf(line + n, sizeof line - n, ",%.3f,%d", s.position_sigma_m, s.degraded ? 1 : 0);
    c.nav_csv += line;
    c.nav_csv += '\n';
  }
  core::RangefinderSim sim(model, world);
  const double rate = model.cal.sample_rate_hz;
  const auto n = static_cast<uint64_t>(c.truth.back().stamp_ns * 1e-9 * rate);
  c.samples.reserve(n);
  core::BlockWriter block;
  for (uint64_t i = 0; i < n; ++i) {
    const double t = i / rate;
    const double k = t * nav_rate_hz;
    const size_t a = std::min(c.truth.size() - 1, static_cast<size_t>(k));
    const size_t b = std::min(c.truth.size() - 1, a + 1);
    const int64_t tn = static_cast<int64_t>(std::llround(t * 1e9));
    const auto p = core::interpolate({c.truth[a].stamp_ns, c.truth[a].pose}, {c.truth[b].stamp_ns, c.truth[b].pose},
                                     std::clamp(tn, c.truth[a].stamp_ns, c.truth[b].stamp_ns));
    const core::SimSample s = sim.sample(i, p ? *p : c.truth[a].pose);
    c.samples.push_back(s);
    if (binary && blocks) {
      block.push(i, {s.angle_count, s.range_count, s.no_return ? core::kFrameNoReturn : core::kFrameOk}, c.laser);
    } else if (binary) {
      const auto f = core::encodeFrame(static_cast<uint16_t>(i), s.angle_count, s.range_count,
                                       s.no_return ? core::kFrameNoReturn : core::kFrameOk);
      c.laser.append(reinterpret_cast<const char*>(f.data()), f.size());
    } else {
      c.laser += core::encodeAscii(s.no_return, s.angle_count, s.range_count);
    }
  }
  block.flush(c.laser);  // the last, partial block
  return c;
}

}  // namespace helimap::replay

#include "helimap/core/rangefinder.hpp"

#include "helimap/core/pipeline.hpp"

#include <cmath>

namespace helimap::core {

RangefinderSim::RangefinderSim(const RangefinderModel& m, const World& world) : m_(m), world_(world), rng_(m.seed) {
  m_.cal.validate();
}

Pose RangefinderSim::mountPose() const {
  return sensorMount(m_.cal);
}

double RangefinderSim::servoAngle(uint64_t i) const {
  const double sps = m_.cal.samples_per_sweep;
  const double s = std::fmod(static_cast<double>(i), 2 * sps);
  const double f = s < sps ? s / sps : 2 - s / sps;  // 0..1..0
  return -m_.sweep_half_angle_rad + 2 * m_.sweep_half_angle_rad * f;
}

SimSample RangefinderSim::sample(uint64_t i, const Pose& body) {
  std::uniform_real_distribution<double> u01(0, 1);
  std::normal_distribution<double> n01(0, 1);
  SimSample s{};
  s.index = i;
  const double az = servoAngle(i);
  s.true_azimuth_rad = az;
  const double ac = std::round((az - m_.cal.angle0_rad) / m_.cal.angle_res_rad);
  s.angle_count = static_cast<uint8_t>(std::clamp(ac, 0.0, 255.0));
  const Pose sensor = body.compose(mountPose());
  const Vec3 dir = sensor.orientation * Vec3(std::cos(az), std::sin(az), 0);
  const auto hit = world_.raycast(sensor.position, dir, m_.max_range_m, i / m_.cal.sample_rate_hz);
  s.true_range_m = hit ? *hit : std::nan("");
  double r;
  if (u01(rng_) < m_.spurious_prob) {
    r = m_.cal.min_range_m + u01(rng_) * ((hit ? *hit : m_.max_range_m) - m_.cal.min_range_m);
  } else if (!hit || u01(rng_) < m_.dropout_prob) {
    s.no_return = true;
    return s;
  } else {
    r = *hit + m_.range_sigma_m * n01(rng_);
  }
  const double rc = std::round((r - m_.cal.min_range_m) / m_.cal.range_res_m);
  if (rc < 0 || rc > m_.cal.max_count) {
    s.no_return = true;
    return s;
  }
  s.range_count = static_cast<uint16_t>(rc);
  return s;
}

std::vector<LidarPoint> lidarScan(const LidarModel& m, const World& w, const Pose& sp, std::mt19937_64& rng) {
  std::normal_distribution<double> n01(0, 1);
  std::vector<LidarPoint> out;
  out.reserve(size_t(m.beams) * m.azimuths);
  for (int b = 0; b < m.beams; ++b) {
    const double el =
        m.beams == 1 ? 0 : m.min_elevation_rad + (m.max_elevation_rad - m.min_elevation_rad) * b / (m.beams - 1);
    for (int a = 0; a < m.azimuths; ++a) {
      const double az = -M_PI + 2 * M_PI * a / m.azimuths;
      const Vec3 d = sp.orientation * Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      const auto hit = w.raycast(sp.position, d, m.max_range_m);
      if (hit)
        out.push_back({az, el, *hit + m.range_sigma_m * n01(rng), false});
      else
        out.push_back({az, el, m.max_range_m, true});
    }
  }
  return out;
}

}  // namespace helimap::core

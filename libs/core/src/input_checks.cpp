#include "helimap/core/input_checks.hpp"

#include <cmath>

namespace helimap::core {

namespace {
// mission stamps are ns since the epoch (a replay may start before it: negative); past +-2^62
// the arithmetic on them can overflow
constexpr int64_t kMaxStampNs = int64_t(1) << 62;
}  // namespace

std::string checkScanHeader(double min_range_m, double max_range_m, int64_t first_stamp_ns, int64_t sample_period_ns,
                            size_t samples, uint64_t max_slot, const float offset_m[3], const float rpy_rad[3],
                            const ScanLimits& lim) {
  if (!std::isfinite(min_range_m) || !std::isfinite(max_range_m) || min_range_m < 0 || max_range_m <= min_range_m ||
      max_range_m > lim.max_range_m)
    return "scan_bad_range_limits: min_range_m " + std::to_string(min_range_m) + ", max_range_m " +
           std::to_string(max_range_m) + " (expected 0 <= min < max <= " + std::to_string(lim.max_range_m) + ")";
  if (samples > lim.max_samples)
    return "scan_too_many_samples: " + std::to_string(samples) + " (at most " + std::to_string(lim.max_samples) + ")";
  if (sample_period_ns < 0 || sample_period_ns > lim.max_sample_period_ns)
    return "scan_bad_period: sample_period_ns " + std::to_string(sample_period_ns);
  if (first_stamp_ns < -kMaxStampNs || first_stamp_ns > kMaxStampNs)
    return "scan_bad_stamp: first_stamp_ns " + std::to_string(first_stamp_ns);
  // the last sample's stamp must not overflow either
  // (in double: kMaxStampNs - first_stamp_ns reaches 2^63 for the earliest stamp allowed; found by the delta fuzzer)
  if (max_slot > 0 && double(max_slot) * double(sample_period_ns) > double(kMaxStampNs) - double(first_stamp_ns))
    return "scan_bad_stamp: slot " + std::to_string(max_slot) + " x period overflows the stamp";
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(offset_m[i]) || std::fabs(offset_m[i]) > lim.max_mount_offset_m)
      return "scan_bad_mount: offset " + std::to_string(offset_m[i]) + " m";
    if (!std::isfinite(rpy_rad[i]) || std::fabs(rpy_rad[i]) > 7.0)
      return "scan_bad_mount: angle " + std::to_string(rpy_rad[i]) + " rad";
  }
  return {};
}

std::string checkNav(int64_t stamp_ns, const double position_m[3], const double rpy_rad[3], const NavLimits& lim) {
  if (stamp_ns < -kMaxStampNs || stamp_ns > kMaxStampNs) return "nav_bad_stamp: stamp_ns " + std::to_string(stamp_ns);
  for (int i = 0; i < 3; ++i) {
    if (!std::isfinite(position_m[i]) || std::fabs(position_m[i]) > lim.max_abs_position_m)
      return "nav_out_of_range: position " + std::to_string(position_m[i]) +
             " m (|x| <= " + std::to_string(lim.max_abs_position_m) + ")";
    if (!std::isfinite(rpy_rad[i]) || std::fabs(rpy_rad[i]) > 100.0)
      return "nav_out_of_range: angle " + std::to_string(rpy_rad[i]) + " rad";
  }
  return {};
}

}  // namespace helimap::core

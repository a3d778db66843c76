// Checks of what arrives from other processes, before it reaches the core
// (docs/security.md, "Every input validated"). Pure: each returns "" when the
// input is acceptable, else "<reason>: <what was wrong>", the reason a short
// word for the reject counters.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace helimap::core {

struct ScanLimits {
  double max_range_m = 10000;  // no rangefinder of this kind reaches further
  size_t max_samples = 65536;  // samples in one batch
  int64_t max_sample_period_ns = 1'000'000'000;
  double max_mount_offset_m = 100;  // sensor offset from the body origin
};

// A ScanBatch's header: ranges, stamps (|stamp| <= 2^62), size and mount.
std::string checkScanHeader(double min_range_m, double max_range_m, int64_t first_stamp_ns, int64_t sample_period_ns,
                            size_t samples, uint64_t max_slot, const float offset_m[3], const float rpy_rad[3],
                            const ScanLimits& limits);

struct NavLimits {
  double max_abs_position_m = 1e6;  // |north|, |east|, |down| from the mission origin
};

// A NavState's numbers (its quality is checked by the caller).
std::string checkNav(int64_t stamp_ns, const double position_m[3], const double rpy_rad[3], const NavLimits& limits);

}  // namespace helimap::core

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

// A LocalMapSnapshot's header: its kind (0 window, 1 evicted), stamps, the grid's origin, cell and
// dimensions, the value kind; the boxes are checked as a delta's leaves are.
std::string checkSnapshotHeader(uint8_t kind, int64_t stamp_ns, int64_t oldest_sample_stamp_ns,
                                const double origin_m[3], float cell_size_m, const uint32_t dims[3],
                                uint8_t value_kind);

// A SharedMapDelta's versions (docs/live-map.md): base 0 (the whole map) or before version, in
// the same epoch (the high 32 bits), and at most max_step versions on (a near-UINT64_MAX version
// would make every real delta of the epoch look stale to a replica).
std::string checkSharedVersions(uint64_t base_version, uint64_t version, uint64_t max_step = uint64_t(1) << 24);

struct DiagnosticsLimits {
  size_t max_text = 4096;      // the component's name, its message
  size_t max_name = 128;       // a counter's name
  size_t max_counters = 1024;  // counters in one sample
  size_t max_components = 32;  // components a reader keeps per vehicle (the caller's rule)
};

// A Diagnostics sample's texts and counters (`counters`: anything with a `const char* name`).
std::string checkDiagnosticsTexts(const char* component, const char* message, const DiagnosticsLimits& limits);
std::string checkCounterName(const char* name, const DiagnosticsLimits& limits);
template <class Counters>
std::string checkDiagnostics(const char* component, const char* message, size_t n, const Counters& counters,
                             const DiagnosticsLimits& limits = {}) {
  if (std::string why = checkDiagnosticsTexts(component, message, limits); !why.empty()) return why;
  if (n > limits.max_counters)
    return "too_many_counters: " + std::to_string(n) + " (at most " + std::to_string(limits.max_counters) + ")";
  for (const auto& c : counters)
    if (std::string why = checkCounterName(c.name, limits); !why.empty()) return why;
  return {};
}

}  // namespace helimap::core

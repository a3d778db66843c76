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

std::string checkSnapshotHeader(uint8_t kind, int64_t stamp_ns, int64_t oldest_sample_stamp_ns,
                                const double origin_m[3], float cell_size_m, const uint32_t dims[3],
                                uint8_t value_kind) {
  if (kind > 1) return "bad_header: kind " + std::to_string(kind) + " (0 window, 1 evicted)";
  if (stamp_ns < -kMaxStampNs || stamp_ns > kMaxStampNs) return "bad_header: stamp_ns " + std::to_string(stamp_ns);
  if (oldest_sample_stamp_ns < -kMaxStampNs || oldest_sample_stamp_ns > kMaxStampNs)
    return "bad_header: oldest_sample_stamp_ns " + std::to_string(oldest_sample_stamp_ns);
  if (!std::isfinite(cell_size_m) || cell_size_m <= 0 || cell_size_m > 100)
    return "bad_header: cell_size_m " + std::to_string(cell_size_m) + " (expected 0 < cell <= 100)";
  double cells = 1;
  for (int i = 0; i < 3; ++i) {
    // the site's extent (DeltaLimits::site_extent_m, 100 km) bounds where a window can stand
    if (!std::isfinite(origin_m[i]) || std::fabs(origin_m[i]) > 1e5)
      return "bad_header: origin " + std::to_string(origin_m[i]) + " m";
    if (dims[i] == 0 || dims[i] > 65536) return "bad_header: dims " + std::to_string(dims[i]);
    cells *= dims[i];
  }
  if (cells > double(uint64_t(1) << 31)) return "bad_header: a grid of " + std::to_string(cells) + " cells";
  if (value_kind > 1) return "bad_header: value_kind " + std::to_string(value_kind) + " (0 integer, 1 log-odds)";
  return {};
}

std::string checkSharedVersions(uint64_t base, uint64_t version, uint64_t max_step) {
  if (version == 0) return "bad_version: version 0";
  if (base == 0) return {};
  if (version <= base)
    return "bad_version: version " + std::to_string(version) + " not after its base " + std::to_string(base);
  if ((version >> 32) != (base >> 32))
    return "bad_version: base " + std::to_string(base) + " and version " + std::to_string(version) +
           " of different epochs";
  if (version - base > max_step)
    return "bad_version: " + std::to_string(version - base) + " versions in one delta (at most " +
           std::to_string(max_step) + ")";
  return {};
}

namespace {
// a C string's length, looking at most max + 1 bytes (nullptr: empty)
size_t boundedLength(const char* s, size_t max) {
  if (s == nullptr) return 0;
  size_t n = 0;
  while (n <= max && s[n] != 0) ++n;
  return n;
}
}  // namespace

std::string checkDiagnosticsTexts(const char* component, const char* message, const DiagnosticsLimits& lim) {
  if (boundedLength(component, lim.max_text) > lim.max_text || boundedLength(component, lim.max_text) == 0)
    return "bad_text: the component's name is empty or longer than " + std::to_string(lim.max_text) + " bytes";
  if (boundedLength(message, lim.max_text) > lim.max_text)
    return "bad_text: the message is longer than " + std::to_string(lim.max_text) + " bytes";
  return {};
}

std::string checkCounterName(const char* name, const DiagnosticsLimits& lim) {
  const size_t n = boundedLength(name, lim.max_name);
  if (n == 0 || n > lim.max_name)
    return "bad_counter: a counter's name is empty or longer than " + std::to_string(lim.max_name) + " bytes";
  return {};
}

}  // namespace helimap::core

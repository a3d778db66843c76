// The mission clock: every process of a mission stamps with ns since the
// mission epoch (docs/conventions.md). The launcher sets HELIMAP_MISSION_EPOCH_NS
// (CLOCK_REALTIME ns) for all its processes; a process started by hand uses
// its own start time.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <ctime>

namespace helimap::runtime {

inline int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

inline int64_t missionEpochNs() {
  static const int64_t epoch = [] {
    if (const char* e = std::getenv("HELIMAP_MISSION_EPOCH_NS")) {
      char* end = nullptr;
      const long long v = std::strtoll(e, &end, 10);
      if (end && *end == '\0' && v > 0) return static_cast<int64_t>(v);
    }
    return realtimeNs();
  }();
  return epoch;
}

// ns since the mission epoch, now.
inline int64_t missionNowNs() {
  return realtimeNs() - missionEpochNs();
}

}  // namespace helimap::runtime

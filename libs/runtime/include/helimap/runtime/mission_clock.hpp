// The mission clock: every process of a mission stamps with ns since the
// mission epoch (docs/conventions.md). The launcher sets HELIMAP_MISSION_EPOCH_NS
// (CLOCK_REALTIME ns) for all its processes; a process started by hand uses
// its own start time.
//
// Simulated time (docs/conventions.md, "Mission time"): the launcher's
// --speed S (1 to 100) sets HELIMAP_MISSION_SPEED = S for every process, and mission time
// runs S times as fast as real time from the epoch on:
//   mission_ns = (CLOCK_REALTIME - epoch) * S.
// Every process computes the same mission time from the same two numbers, so
// stamps, leases, lock expiries, delta periods and the simulators all follow
// one clock; the launcher also publishes it (helimap/clock) for tools and
// tests. Periods and intervals that mean mission time go through toReal() /
// missionSteadyNs(); what is about the machine (polls, save intervals,
// diagnostics, DDS QoS, socket and device timeouts) stays in real time.
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <limits>
#include <mutex>
#include <string_view>

namespace helimap::runtime {

inline int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// A stepped mission (helimap-launch --step; docs/conventions.md): the launcher sets
// HELIMAP_MISSION_CLOCK=follow and HELIMAP_MISSION_UNTIL_NS for its processes, which then follow
// its clock topic (runtime::runHosted): mission time = min((real - epoch) * speed, until), and each
// step sets a new epoch and a new until together. Off (the default): the epoch never changes and
// nothing here is read.
struct SteppedClock {
  std::atomic<bool> on{false};
  std::mutex m;
  int64_t epoch = 0, until = 0;
  int64_t last = std::numeric_limits<int64_t>::min();  // mission time never goes back
};
inline int64_t envInt(const char* name, int64_t fallback) {
  if (const char* e = std::getenv(name)) {
    char* end = nullptr;
    const long long v = std::strtoll(e, &end, 10);
    if (end && end != e && *end == '\0') return static_cast<int64_t>(v);
  }
  return fallback;
}
inline SteppedClock& steppedClock() {
  static SteppedClock c;
  static std::once_flag once;
  std::call_once(once, [] {
    const char* f = std::getenv("HELIMAP_MISSION_CLOCK");
    if (!f || std::string_view(f) != "follow") return;
    c.epoch = envInt("HELIMAP_MISSION_EPOCH_NS", 0);
    c.until = envInt("HELIMAP_MISSION_UNTIL_NS", 0);
    c.on = c.epoch > 0;
  });
  return c;
}
// A new run of a stepped mission (the launcher's clock topic); a no-op unless following.
inline void setSteppedClock(int64_t epoch_realtime_ns, int64_t until_mission_ns) {
  SteppedClock& c = steppedClock();
  if (!c.on) return;
  std::lock_guard<std::mutex> g(c.m);
  c.epoch = epoch_realtime_ns;
  c.until = until_mission_ns;
}
inline bool steppedTime() {
  return steppedClock().on;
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

// Bounds of the speed of mission time (a value outside them, or one that does not parse: 1).
// Not slower than real time: what is about the machine (the nav deadline, DDS deadlines) is in
// real time and would be missed by a slowed-down mission.
inline constexpr double kMinSpeed = 1.0;
inline constexpr double kMaxSpeed = 100.0;

// $HELIMAP_MISSION_SPEED: mission seconds per real second (1: real time).
inline double missionSpeed() {
  static const double speed = [] {
    if (const char* e = std::getenv("HELIMAP_MISSION_SPEED")) {
      char* end = nullptr;
      const double v = std::strtod(e, &end);
      if (end && end != e && *end == '\0' && std::isfinite(v) && v >= kMinSpeed && v <= kMaxSpeed) return v;
    }
    return 1.0;
  }();
  return speed;
}
inline bool simulatedTime() {
  return missionSpeed() != 1.0;
}

// A clock fault injected by a test (docs/reliability.md, "Clock faults"; set from
// $HELIMAP_CLOCK_FAULT by runHosted): this process's mission clock reads `step_ns` more from
// mission time `at_ns` on (a wall clock stepped, as by NTP), and runs `drift_ppm` fast from the
// mission's start. Off unless set; nothing else reads it.
struct ClockFault {
  std::atomic<bool> on{false};
  int64_t step_ns = 0, at_ns = 0;
  double drift_ppm = 0;
};
inline ClockFault& clockFault() {
  static ClockFault f;
  return f;
}
inline int64_t withClockFault(int64_t t) {
  const ClockFault& f = clockFault();
  if (!f.on.load(std::memory_order_acquire)) return t;
  double v = static_cast<double>(t) * (1.0 + f.drift_ppm * 1e-6);
  if (t >= f.at_ns) v += static_cast<double>(f.step_ns);
  return static_cast<int64_t>(std::llround(std::clamp(v, -9.0e18, 9.0e18)));
}

// ns since the mission epoch, now, on the mission clock, without an injected clock fault.
inline int64_t missionNowTrueNs() {
  if (SteppedClock& c = steppedClock(); c.on) {
    std::lock_guard<std::mutex> g(c.m);
    const double v = static_cast<double>(realtimeNs() - c.epoch) * missionSpeed();
    const int64_t t = std::min(static_cast<int64_t>(std::llround(std::clamp(v, -9.0e18, 9.0e18))), c.until);
    c.last = std::max(c.last, t);
    return c.last;
  }
  const int64_t real = realtimeNs() - missionEpochNs();
  const double s = missionSpeed();
  if (s == 1.0) return real;
  // bounded: an epoch decades away (a bad HELIMAP_MISSION_EPOCH_NS) must not overflow
  return static_cast<int64_t>(std::llround(std::clamp(static_cast<double>(real) * s, -9.0e18, 9.0e18)));
}

// ns since the mission epoch, now, on the mission clock (this process's: with a clock fault
// a test injected, off by it).
inline int64_t missionNowNs() {
  return withClockFault(missionNowTrueNs());
}

// A monotonic clock that runs at mission speed (for intervals and timeouts in
// mission time on this host: lease clocks, throttles); its zero is arbitrary.
inline int64_t missionSteadyNs() {
  if (steppedTime()) return missionNowNs();  // stands still with the mission between steps
  const int64_t ns =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  const double s = missionSpeed();
  return s == 1.0 ? ns : static_cast<int64_t>(std::clamp(static_cast<double>(ns) * s, -9.0e18, 9.0e18));
}

// The real time that a mission-time duration takes (at least 1 us).
inline std::chrono::nanoseconds toReal(std::chrono::nanoseconds mission) {
  const double s = missionSpeed();
  const auto ns = s == 1.0 ? mission.count() : static_cast<int64_t>(static_cast<double>(mission.count()) / s);
  return std::chrono::nanoseconds(ns < 1000 ? 1000 : ns);
}
inline std::chrono::nanoseconds toRealSeconds(double mission_s) {
  return toReal(std::chrono::nanoseconds(static_cast<int64_t>(std::llround(mission_s * 1e9))));
}

}  // namespace helimap::runtime

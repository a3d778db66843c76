// The launcher's one status line (on a terminal, refreshed in place while the
// mission runs): mission clock, per vehicle samples/s, map size and delta age,
// the shared map's size and the lock holder. Pure: the supervisor feeds it
// what its DDS readers take (Diagnostics, MapStats, LockGrant) with its clock.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>

namespace helimap::launch {

class Glance {
 public:
  // a scanner driver's Diagnostics: its samples out so far
  void driverSamples(uint32_t vehicle, uint64_t samples_out, double now_s) {
    auto& v = v_[vehicle];
    if (v.samples_at >= 0 && samples_out >= v.samples && now_s > v.samples_at)
      v.rate = (samples_out - v.samples) / (now_s - v.samples_at);
    v.samples = samples_out;
    v.samples_at = now_s;
  }
  // a vehicle's MapStats (map_id = vehicle)
  void vehicleLeaves(uint32_t vehicle, uint64_t leaves) { v_[vehicle].leaves = leaves; }
  // the shared map's MapStats: its leaves and, per vehicle, the deltas applied
  void sharedLeaves(uint64_t leaves) { shared_leaves_ = leaves; }
  void deltasApplied(uint32_t vehicle, uint64_t applied, double now_s) {
    auto& v = v_[vehicle];
    if (applied != v.applied || v.delta_at < 0) v.delta_at = now_s;
    v.applied = applied;
  }
  void lock(uint32_t holder) { holder_ = holder; }

  [[nodiscard]] std::string line(double mission_s, double now_s) const {
    std::string s;
    char b[160];
    std::snprintf(b, sizeof b, "t %6.1f s", mission_s);
    s += b;
    for (const auto& [id, v] : v_) {
      const double age = v.delta_at < 0 ? -1 : now_s - v.delta_at;
      std::snprintf(b, sizeof b, " | heli%u %5.0f/s %s lv %s", id, v.rate, kilo(v.leaves).c_str(),
                    age < 0 ? "no delta" : ("delta " + oneDecimal(age) + " s ago").c_str());
      s += b;
    }
    s += " | shared " + kilo(shared_leaves_) + " lv | lock " + (holder_ ? "heli" + std::to_string(holder_) : "free");
    return s;
  }

 private:
  static std::string kilo(uint64_t n) {
    char b[32];
    if (n >= 1000000)
      std::snprintf(b, sizeof b, "%.1fM", n / 1e6);
    else if (n >= 1000)
      std::snprintf(b, sizeof b, "%.1fk", n / 1e3);
    else
      std::snprintf(b, sizeof b, "%llu", static_cast<unsigned long long>(n));
    return b;
  }
  static std::string oneDecimal(double x) {
    char b[32];
    std::snprintf(b, sizeof b, "%.1f", x);
    return b;
  }
  struct V {
    uint64_t samples = 0, leaves = 0, applied = 0;
    double samples_at = -1, rate = 0, delta_at = -1;
  };
  std::map<uint32_t, V> v_;
  uint64_t shared_leaves_ = 0;
  uint32_t holder_ = 0;
};

}  // namespace helimap::launch

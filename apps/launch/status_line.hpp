// The launcher's one status line (on a terminal, refreshed in place while the
// mission runs): mission clock, per vehicle samples/s, map size and delta age,
// the shared map's size and the lock holder. Pure: the supervisor feeds it
// what its DDS readers take (Diagnostics, MapStats, LockGrant) with its clock.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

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

// The mission's latency figures per vehicle, from the components' own
// Diagnostics counters: the local mapper's latency_{p50,p99,max}_us (a batch's
// last sample stamp -> integrated in the window) and the merger's
// stamp_to_shared_{p50,p99,max}_us_v<vehicle> (the oldest laser sample behind
// an applied delta -> in the shared map). Pure, like Glance.
class LatencyTable {
 public:
  struct Row {
    double local_ms[3] = {-1, -1, -1};   // p50, p99, max
    double shared_ms[3] = {-1, -1, -1};  // p50, p99, max
    // every observation in power-of-two bins: upper edge (us) -> count (latency_hist_le_<N>_us)
    std::map<uint64_t, uint64_t> local_hist, shared_hist;
  };
  void localMapper(uint32_t vehicle, const std::string& counter, uint64_t us) {
    static const char* k[3] = {"latency_p50_us", "latency_p99_us", "latency_max_us"};
    for (int i = 0; i < 3; ++i)
      if (counter == k[i]) rows_[vehicle].local_ms[i] = us / 1000.0;
    uint64_t le = 0;
    if (histBin(counter, "latency_hist_le_", le)) rows_[vehicle].local_hist[le] = us;
  }
  void merger(const std::string& counter, uint64_t us) {
    static const char* k[3] = {"stamp_to_shared_p50_us_v", "stamp_to_shared_p99_us_v", "stamp_to_shared_max_us_v"};
    for (int i = 0; i < 3; ++i) {
      const std::string p = k[i];
      if (counter.compare(0, p.size(), p) != 0 || counter.size() == p.size()) continue;
      char* end = nullptr;
      const unsigned long v = std::strtoul(counter.c_str() + p.size(), &end, 10);
      if (end && *end == 0) rows_[static_cast<uint32_t>(v)].shared_ms[i] = us / 1000.0;
    }
    // stamp_to_shared_hist_le_<N>_us_v<vehicle>
    const auto vpos = counter.rfind("_us_v");
    uint64_t le = 0;
    if (vpos != std::string::npos && histBin(counter.substr(0, vpos + 3), "stamp_to_shared_hist_le_", le)) {
      char* end = nullptr;
      const unsigned long v = std::strtoul(counter.c_str() + vpos + 5, &end, 10);
      if (end && *end == 0 && counter.size() > vpos + 5) rows_[static_cast<uint32_t>(v)].shared_hist[le] = us;
    }
  }
  // The histograms as CSV: vehicle,stage,le_us,count (stage: stamp_to_local or stamp_to_shared).
  [[nodiscard]] std::string histogramCsv() const {
    std::string s = "vehicle,stage,le_us,count\n";
    for (const auto& [id, r] : rows_) {
      for (const auto& [le, n] : r.local_hist)
        s += std::to_string(id) + ",stamp_to_local," + std::to_string(le) + "," + std::to_string(n) + "\n";
      for (const auto& [le, n] : r.shared_hist)
        s += std::to_string(id) + ",stamp_to_shared," + std::to_string(le) + "," + std::to_string(n) + "\n";
    }
    return s;
  }
  [[nodiscard]] bool empty() const { return rows_.empty(); }
  [[nodiscard]] const std::map<uint32_t, Row>& rows() const { return rows_; }
  // One line per vehicle; "-" where a figure never arrived.
  [[nodiscard]] std::vector<std::string> lines() const {
    std::vector<std::string> out;
    for (const auto& [id, r] : rows_) {
      out.push_back("heli" + std::to_string(id) + "  stamp -> local map p50 " + ms(r.local_ms[0]) + " p99 " +
                    ms(r.local_ms[1]) + " max " + ms(r.local_ms[2]) + " | stamp -> shared map p50 " +
                    ms(r.shared_ms[0]) + " p99 " + ms(r.shared_ms[1]) + " max " + ms(r.shared_ms[2]));
    }
    return out;
  }
  [[nodiscard]] std::string json() const {
    std::string s = "[";
    for (const auto& [id, r] : rows_) {
      if (s.size() > 1) s += ", ";
      s += "{\"vehicle\": " + std::to_string(id) + ", \"stamp_to_local_ms\": " + triple(r.local_ms) +
           ", \"stamp_to_shared_ms\": " + triple(r.shared_ms) + "}";
    }
    return s + "]";
  }

 private:
  // "<prefix><N>_us" -> N
  static bool histBin(const std::string& c, const std::string& prefix, uint64_t& le) {
    if (c.size() <= prefix.size() + 3 || c.compare(0, prefix.size(), prefix) != 0 ||
        c.compare(c.size() - 3, 3, "_us") != 0)
      return false;
    const std::string n = c.substr(prefix.size(), c.size() - prefix.size() - 3);
    if (n.empty() || n.size() > 19 || n.find_first_not_of("0123456789") != std::string::npos) return false;
    le = std::stoull(n);
    return true;
  }
  static std::string ms(double v) {
    if (v < 0) return "-";
    char b[32];
    std::snprintf(b, sizeof b, v < 10 ? "%.2f ms" : "%.0f ms", v);
    return b;
  }
  static std::string triple(const double* v) {
    auto one = [](double x) {
      if (x < 0) return std::string("null");
      char b[32];
      std::snprintf(b, sizeof b, "%.3f", x);
      return std::string(b);
    };
    return "{\"p50\": " + one(v[0]) + ", \"p99\": " + one(v[1]) + ", \"max\": " + one(v[2]) + "}";
  }
  std::map<uint32_t, Row> rows_;
};

}  // namespace helimap::launch

// helimap::runtime — the component base and the process runner.
//
// A component is a class built from (Context, Options) with no main(), so it
// runs as its own process (a short main in apps/ calling runMain) or with
// others in one process on one participant and one executor
// (helimap-container, runHosted).
//
// Call order, from the host (tested in tests/integration/test_container.cpp):
//   construct all (in the given order) -> configure(executor) all -> activate() all
//   -> [executor spins] -> deactivate() all, in reverse order -> shutdown() all,
//   in reverse order -> destruct all, in reverse order
//  * configure: create topics, readers, writers, timers; may throw (startup fails).
//  * activate: start producing (open devices, start timers' work).
//  * deactivate: stop producing; flush what must be flushed (save maps).
//  * shutdown: release resources.
// Diagnostics are published every diagnostics_period by the runner.
#pragma once

#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace helimap::config {
class Schema;
}

namespace helimap::runtime {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3 };

// Line logger to stderr: "<level> <component>[.<vehicle>]: message".
// throttled(key, period) lets a message through at most once per period and
// counts the suppressed ones.
class Logger {
 public:
  Logger(std::string name, LogLevel level = LogLevel::kInfo) : name_(std::move(name)), level_(level) {}
  void log(LogLevel l, const std::string& msg);
  void debug(const std::string& m) { log(LogLevel::kDebug, m); }
  void info(const std::string& m) { log(LogLevel::kInfo, m); }
  void warn(const std::string& m) { log(LogLevel::kWarn, m); }
  void error(const std::string& m) { log(LogLevel::kError, m); }
  void throttled(LogLevel l, const std::string& key, const std::string& msg,
                 std::chrono::milliseconds period = std::chrono::milliseconds(2000));
  void setLevel(LogLevel l) { level_ = l; }

 private:
  std::string name_;
  LogLevel level_;
  std::mutex mu_;
  std::map<std::string, std::pair<std::chrono::steady_clock::time_point, uint64_t>> throttle_;
};

// Health counters a component fills and the runner publishes.
class Health {
 public:
  void in(uint64_t n = 1) { samples_in_ += n; }
  void out(uint64_t n = 1) { samples_out_ += n; }
  void reject(const std::string& reason, uint64_t n = 1) { rejected_[reason] += n; }
  void count(const std::string& name, uint64_t n = 1) { counters_[name] += n; }
  void set(const std::string& name, uint64_t v) { counters_[name] = v; }
  void processingTime(double ms);
  void queueDepth(uint32_t d) { queue_depth_ = d; }
  void status(uint8_t level, std::string msg) {
    level_ = level;
    message_ = std::move(msg);
  }
  [[nodiscard]] uint64_t rejected(const std::string& reason) const {
    auto it = rejected_.find(reason);
    return it == rejected_.end() ? 0 : it->second;
  }
  [[nodiscard]] uint64_t counter(const std::string& name) const {
    auto it = counters_.find(name);
    return it == counters_.end() ? 0 : it->second;
  }
  [[nodiscard]] uint64_t samplesIn() const { return samples_in_; }
  [[nodiscard]] uint64_t samplesOut() const { return samples_out_; }
  [[nodiscard]] const std::map<std::string, uint64_t>& rejectedAll() const { return rejected_; }
  [[nodiscard]] const std::map<std::string, uint64_t>& countersAll() const { return counters_; }
  // Fills a Diagnostics sample (strings point into this object: publish before
  // changing it). Resets the timing window.
  void fill(helimap_msg_Diagnostics& d, std::vector<helimap_msg_Counter>& rej, std::vector<helimap_msg_Counter>& cnt);

 private:
  uint64_t samples_in_ = 0, samples_out_ = 0;
  std::map<std::string, uint64_t> rejected_, counters_;
  double t_sum_ = 0, t_max_ = 0;
  uint64_t t_n_ = 0;
  uint32_t queue_depth_ = 0;
  uint8_t level_ = 0;
  std::string message_ = "ok";
};

// Percentiles of the last `capacity` observations (e.g. latencies in us).
class Percentiles {
 public:
  explicit Percentiles(size_t capacity = 20000) : cap_(capacity) {}
  void add(double v) {
    if (v_.size() < cap_)
      v_.push_back(v);
    else
      v_[next_++ % cap_] = v;
    ++n_;
    max_ = n_ == 1 ? v : std::max(max_, v);
    ++hist_[bin(v)];
  }
  // Every observation (not only the last `capacity`) in bins of powers of two:
  // bin k counts values in (2^(k-1), 2^k], bin 0 those <= 1, the last bin
  // also everything above it (for microseconds: 2^25 us = 33.6 s).
  static constexpr int kBins = 26;
  static int bin(double v) {
    if (!(v > 1)) return 0;
    if (!(v <= 33554432.0)) return kBins - 1;  // 2^25, and infinity
    return std::min(kBins - 1, static_cast<int>(std::ceil(std::log2(v))));
  }
  [[nodiscard]] const std::array<uint64_t, kBins>& histogram() const { return hist_; }
  [[nodiscard]] double at(double q) const {
    if (v_.empty()) return 0;
    std::vector<double> s = v_;
    const size_t k = std::min(s.size() - 1, static_cast<size_t>(q * (s.size() - 1) + 0.5));
    std::nth_element(s.begin(), s.begin() + static_cast<long>(k), s.end());
    return s[k];
  }
  [[nodiscard]] uint64_t count() const { return n_; }
  // the largest of all observations (not only the last `capacity`); 0 before the first
  [[nodiscard]] double max() const { return max_; }

 private:
  size_t cap_, next_ = 0;
  uint64_t n_ = 0;
  double max_ = 0;
  std::vector<double> v_;
  std::array<uint64_t, kBins> hist_{};
};

// Sets `<name>_p50_us<suffix>`, `<name>_p99_us<suffix>` and `<name>_max_us<suffix>`
// from microsecond observations (clamped at 0).
inline void reportPercentiles(Health& h, const std::string& name, const Percentiles& p,
                              const std::string& suffix = "") {
  auto us = [](double v) { return static_cast<uint64_t>(std::max(0.0, v)); };
  h.set(name + "_p50_us" + suffix, us(p.at(0.5)));
  h.set(name + "_p99_us" + suffix, us(p.at(0.99)));
  h.set(name + "_max_us" + suffix, us(p.max()));
}

// Sets `<name>_hist_le_<2^k>_us<suffix>` for each non-empty bin of p's
// histogram (counts of all observations; the last bin also counts slower ones).
inline void reportHistogram(Health& h, const std::string& name, const Percentiles& p, const std::string& suffix = "") {
  const auto& hist = p.histogram();
  for (int k = 0; k < Percentiles::kBins; ++k)
    if (hist[static_cast<size_t>(k)] > 0)
      h.set(name + "_hist_le_" + std::to_string(uint64_t{1} << k) + "_us" + suffix, hist[static_cast<size_t>(k)]);
}

struct Context {
  dds::Participant& participant;
  std::string component;  // e.g. "local_mapper"
  uint32_t vehicle_id = 0;
  Logger& log;
  // Ask the runner to stop with this exit code (e.g. a replay that finished).
  std::function<void(int)> request_exit;
};

// Writes `sample` on the publication `w`. A write that DDS flow control held
// past the writer's max_blocking (a reliable reader that does not take its
// samples: a peer stalled, stopped or overloaded, or a mission at --speed) is
// not fatal: it is counted in `h` (write_timeouts), logged (throttled, naming
// `what`), and false is returned, so the caller decides what the lost sample
// means (the protocols recover from a lost one: docs/reliability.md). Other
// errors throw.
template <class W, class T>
bool writeOrDrop(Context& ctx, Health& h, W& w, const T& sample, const char* what) {
  try {
    w.write(sample);
    return true;
  } catch (const dds::DdsError& e) {
    if (e.code() != DDS_RETCODE_TIMEOUT) throw;
    h.count("write_timeouts");
    ctx.log.throttled(LogLevel::kWarn, "write_timeout",
                      std::string("a ") + what + " write timed out (a reader does not take its samples): dropped");
    return false;
  }
}

// A state file's save clock (the global mapper's map, the merger's shared map): every 200 ms (riding
// on the executor's other wake-ups), when `dirty` and `interval_s` have passed since `last_save`,
// save(). A save that throws is counted (save_failures) and logged: mapping goes on in memory and the
// next tick retries (docs/reliability.md, "Disk faults").
inline void everySave(dds::Executor& exec, Context& ctx, Health& h, const bool& dirty,
                      const std::chrono::steady_clock::time_point& last_save, const double& interval_s,
                      std::function<void()> save) {
  exec.every(
      std::chrono::milliseconds(200),
      [&ctx, &h, &dirty, &last_save, &interval_s, save = std::move(save)] {
        if (!dirty || std::chrono::steady_clock::now() - last_save <
                          std::chrono::milliseconds(static_cast<int64_t>(interval_s * 1000)))
          return;
        try {
          save();
        } catch (const std::exception& e) {
          h.count("save_failures");
          ctx.log.throttled(LogLevel::kError, "save",
                            std::string("save failed (mapping goes on in memory, retried): ") + e.what());
        }
      },
      std::chrono::milliseconds(100));
}

class Component {
 public:
  explicit Component(Context ctx) : ctx_(std::move(ctx)) {}
  virtual ~Component() = default;
  Component(const Component&) = delete;
  Component& operator=(const Component&) = delete;

  virtual void configure(dds::Executor& exec) = 0;
  virtual void activate() {}
  virtual void deactivate() {}
  virtual void shutdown() {}

  Health& health() { return health_; }
  const Context& context() const { return ctx_; }

 protected:
  Context ctx_;
  Health health_;
};

// What a process main() hands the runner.
struct ComponentSpec {
  std::string name;        // "local_mapper"
  std::string executable;  // "helimap-local-mapper"
  std::string summary;     // one line for --help
  // Binds the component's Options to the schema (load and --print-config).
  std::function<void(config::Schema&)> describe;
  // Builds the component after the options are loaded.
  std::function<std::unique_ptr<Component>(Context&)> make;
  bool needs_vehicle_id = true;
};

// The spec of component class C with options O: its own O (shared by the
// schema and the factory), bound by describe(schema, options).
template <class C, class O>
ComponentSpec makeSpec(std::string name, std::string executable, std::string summary, bool needs_vehicle_id,
                       void (*describe)(config::Schema&, O&)) {
  auto options = std::make_shared<O>();
  ComponentSpec s;
  s.name = std::move(name);
  s.executable = std::move(executable);
  s.summary = std::move(summary);
  s.needs_vehicle_id = needs_vehicle_id;
  s.describe = [options, describe](config::Schema& sc) { describe(sc, *options); };
  s.make = [options](Context& ctx) -> std::unique_ptr<Component> { return std::make_unique<C>(ctx, *options); };
  return s;
}

// Parses the command line (--config FILE, --set key=value, --vehicle-id N,
// --domain N, --log-level L, --print-config, --help), loads the options, runs
// the component until SIGINT/SIGTERM or request_exit, and returns the exit
// code: 0 clean, 2 bad command line or config, 1 a runtime failure.
int runMain(int argc, char** argv, const ComponentSpec& spec);

struct HostOptions {
  uint32_t vehicle_id = 0;
  long domain = -1;  // -1: domain 0
  LogLevel level = LogLevel::kInfo;
  // --clock topic: take the mission clock (epoch and speed) from the launcher's helimap/clock
  // before any component is made, waiting at most clock_wait_s for it (a process started by
  // hand into a running mission, also one at --speed S); else from the environment.
  bool clock_from_topic = false;
  double clock_wait_s = 10;
};
// Runs components (their options already loaded through spec.describe) on one
// participant and one executor, in the call order above, until SIGINT/SIGTERM
// or a request_exit; publishes each one's Diagnostics. Returns the exit code
// (1 when construction or configuration throws).
int runHosted(const std::vector<ComponentSpec>& specs, const HostOptions& options);

// "debug|info|warn|error" -> level; false for anything else.
bool parseLogLevel(const std::string& name, LogLevel& out);
// $HELIMAP_DOMAIN, or -1.
long envDomain();

// Diagnostics period used by runMain.
inline constexpr std::chrono::milliseconds kDiagnosticsPeriod{1000};

}  // namespace helimap::runtime

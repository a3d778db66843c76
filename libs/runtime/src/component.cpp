#include "helimap/runtime/component.hpp"

#include "helimap/config/schema.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>

namespace helimap::runtime {

void Logger::log(LogLevel l, const std::string& msg) {
  if (l < level_) return;
  static const char* names[] = {"debug", "info", "warn", "error"};
  std::lock_guard<std::mutex> g(mu_);
  std::fprintf(stderr, "%s %s: %s\n", names[static_cast<int>(l)], name_.c_str(), msg.c_str());
  std::fflush(stderr);
}

void Logger::throttled(LogLevel l, const std::string& key, const std::string& msg, std::chrono::milliseconds period) {
  const auto now = std::chrono::steady_clock::now();
  uint64_t suppressed = 0;
  {
    std::lock_guard<std::mutex> g(mu_);
    auto& [last, n] = throttle_[key];
    if (last.time_since_epoch().count() != 0 && now - last < period) {
      ++n;
      return;
    }
    suppressed = n;
    n = 0;
    last = now;
  }
  log(l, suppressed ? msg + " (" + std::to_string(suppressed) + " similar suppressed)" : msg);
}

void Health::processingTime(double ms) {
  t_sum_ += ms;
  t_max_ = std::max(t_max_, ms);
  ++t_n_;
}

void Health::fill(helimap_msg_Diagnostics& d, std::vector<helimap_msg_Counter>& rej,
                  std::vector<helimap_msg_Counter>& cnt) {
  d.level = level_;
  d.message = const_cast<char*>(message_.c_str());
  d.samples_in = samples_in_;
  d.samples_out = samples_out_;
  d.processing_time_ms_mean = t_n_ ? static_cast<float>(t_sum_ / t_n_) : 0.f;
  d.processing_time_ms_max = static_cast<float>(t_max_);
  d.queue_depth = queue_depth_;
  rej.clear();
  cnt.clear();
  for (auto& [k, v] : rejected_) rej.push_back({const_cast<char*>(k.c_str()), v});
  for (auto& [k, v] : counters_) cnt.push_back({const_cast<char*>(k.c_str()), v});
  dds::borrow(d.rejected, rej);
  dds::borrow(d.counters, cnt);
  t_sum_ = t_max_ = 0;
  t_n_ = 0;
}

namespace {

void usage(const ComponentSpec& s) {
  std::cout << "usage: " << s.executable << " [--config FILE] [--set KEY=VALUE]..."
            << (s.needs_vehicle_id ? " --vehicle-id N" : " [--vehicle-id N]")
            << " [--domain N] [--log-level debug|info|warn|error] [--clock own|topic [--clock-wait S]]\n"
            << "       " << s.executable << " --print-config | --help\n\n"
            << s.summary << "\n\n"
            << "  --config FILE     options (YAML); unknown keys and bad values stop startup\n"
            << "  --config-section K  use the map under top-level key K of the file (e.g. config/thesis.yaml)\n"
            << "  --set KEY=VALUE   override one option, e.g. --set local_map.cell_size_m=0.25\n"
            << "  --vehicle-id N    the vehicle this instance serves (1..)\n"
            << "  --domain N        DDS domain id (default: $HELIMAP_DOMAIN or 0)\n"
            << "  --clock topic     take the mission clock (epoch, speed) from helimap-launch's helimap/clock:\n"
            << "                    for a process started by hand into a running mission (default: own, from\n"
            << "                    $HELIMAP_MISSION_EPOCH_NS and $HELIMAP_MISSION_SPEED, or this process' start)\n"
            << "  --clock-wait S    with --clock topic: give up (exit 1) when no clock came in S seconds (10)\n"
            << "  --print-config    print every option with its default and exit\n"
            << "DDS: set CYCLONEDDS_URI (e.g. file://config/dds/loopback.xml).\n"
            << "Exit status: 0 clean, 1 runtime failure, 2 bad command line or config.\n";
}

// --clock topic: the launcher's clock, set in this process' environment before any component
// is made, so every later missionEpochNs() / missionSpeed() reads it (they read the environment once).
bool adoptMissionClock(const dds::Participant& participant, double wait_s, Logger& log) {
  helimap_msg_MissionClock got{};
  bool have = false;
  {
    const dds::Qos q = dds::profiles::clock();
    dds::Subscription<helimap_msg_MissionClock> sub(participant, dds::topics::kClock, q, q);
    dds::waitFor(
        [&] {
          sub.take([&](const helimap_msg_MissionClock& c, const dds_sample_info_t&) {
            if (c.epoch_realtime_ns > 0 && c.speed >= kMinSpeed && c.speed <= kMaxSpeed) {
              got = c;
              have = true;
            }
          });
          return have;
        },
        std::chrono::milliseconds(static_cast<int64_t>(wait_s * 1000)));
  }
  if (!have) {
    log.error("--clock topic: no mission clock on " + std::string(dds::topics::kClock) + " in " +
              std::to_string(static_cast<int>(wait_s)) + " s (is helimap-launch running a mission on domain " +
              std::to_string(participant.domain()) + "?)");
    return false;
  }
  setenv("HELIMAP_MISSION_EPOCH_NS", std::to_string(got.epoch_realtime_ns).c_str(), 1);
  if (got.stepped) {  // a stepped mission: follow its steps too
    setenv("HELIMAP_MISSION_CLOCK", "follow", 1);
    setenv("HELIMAP_MISSION_UNTIL_NS", std::to_string(got.until_mission_ns).c_str(), 1);
  }
  char speed[32];
  std::snprintf(speed, sizeof speed, "%.17g", got.speed);
  setenv("HELIMAP_MISSION_SPEED", speed, 1);
  log.info("mission clock from " + std::string(dds::topics::kClock) + ": epoch " +
           std::to_string(got.epoch_realtime_ns) + " ns, speed " + speed + "x");
  return true;
}

// A stepped mission's clock: every step of the launcher (helimap/clock) moves this process'
// mission clock (runtime::setSteppedClock), from a thread of its own so that a busy executor
// does not hold the clock back.
class ClockFollower {
 public:
  explicit ClockFollower(const dds::Participant& p) : sub_(p, dds::topics::kClock, qos(), qos()) {
    thread_ = std::thread([this] {
      while (!stop_) {
        sub_.take([](const helimap_msg_MissionClock& c, const dds_sample_info_t&) {
          if (c.stepped && c.epoch_realtime_ns > 0) setSteppedClock(c.epoch_realtime_ns, c.until_mission_ns);
        });
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    });
  }
  ~ClockFollower() {
    stop_ = true;
    thread_.join();
  }
  ClockFollower(const ClockFollower&) = delete;
  ClockFollower& operator=(const ClockFollower&) = delete;

 private:
  static dds::Qos qos() { return dds::profiles::clock(); }
  dds::Subscription<helimap_msg_MissionClock> sub_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

// $HELIMAP_CLOCK_FAULT (docs/reliability.md, "Clock faults"): a comma-separated list of
// SELECTOR:step:SECONDS[@AT_S] or SELECTOR:drift:PPM; SELECTOR is a vehicle id (0: the site's
// processes) or *, optionally /COMPONENT (e.g. 2/scanner_driver). The first entry that selects
// this process applies; "" when none does, else what it set (for the log). Throws on a bad entry.
std::string applyClockFault(const std::string& spec, uint32_t vehicle, const std::vector<std::string>& components) {
  std::stringstream list(spec);
  for (std::string entry; std::getline(list, entry, ',');) {
    if (entry.empty()) continue;
    const auto bad = [&](const std::string& why) {
      return std::runtime_error("HELIMAP_CLOCK_FAULT: '" + entry + "': " + why +
                                " (expected SELECTOR:step:SECONDS[@AT_S] or SELECTOR:drift:PPM)");
    };
    const auto c1 = entry.find(':'), c2 = entry.find(':', c1 == std::string::npos ? c1 : c1 + 1);
    if (c1 == std::string::npos || c2 == std::string::npos) throw bad("three fields separated by ':'");
    std::string sel = entry.substr(0, c1), comp;
    const std::string kind = entry.substr(c1 + 1, c2 - c1 - 1), value = entry.substr(c2 + 1);
    if (const auto sl = sel.find('/'); sl != std::string::npos) {
      comp = sel.substr(sl + 1);
      sel = sel.substr(0, sl);
    }
    bool selected = sel == "*";
    if (!selected) {
      char* end = nullptr;
      const unsigned long v = std::strtoul(sel.c_str(), &end, 10);
      if (sel.empty() || *end != '\0') throw bad("selector '" + sel + "' is not a vehicle id or *");
      selected = v == vehicle;
    }
    if (selected && !comp.empty()) selected = std::find(components.begin(), components.end(), comp) != components.end();
    auto number = [&](const std::string& t, double lim) {
      char* end = nullptr;
      const double v = std::strtod(t.c_str(), &end);
      if (t.empty() || *end != '\0' || !std::isfinite(v) || std::abs(v) > lim)
        throw bad("'" + t + "' is not a number within +-" + std::to_string(lim));
      return v;
    };
    double step = 0, at = 0, ppm = 0;
    if (kind == "step") {
      const auto a = value.find('@');
      step = number(value.substr(0, a), 86400);
      if (a != std::string::npos) at = number(value.substr(a + 1), 1e7);
    } else if (kind == "drift") {
      ppm = number(value, 1e5);
    } else {
      throw bad("kind '" + kind + "' is not step or drift");
    }
    if (!selected) continue;
    ClockFault& f = clockFault();
    f.step_ns = static_cast<int64_t>(std::llround(step * 1e9));
    f.at_ns = static_cast<int64_t>(std::llround(at * 1e9));
    f.drift_ppm = ppm;
    f.on.store(true, std::memory_order_release);
    return kind == "step"
               ? "clock stepped by " + std::to_string(step) + " s at mission time " + std::to_string(at) + " s"
               : "clock drifting " + std::to_string(ppm) + " ppm";
  }
  return {};
}

bool parseLogLevel(const std::string& l, LogLevel& out) {
  if (l == "debug")
    out = LogLevel::kDebug;
  else if (l == "info")
    out = LogLevel::kInfo;
  else if (l == "warn")
    out = LogLevel::kWarn;
  else if (l == "error")
    out = LogLevel::kError;
  else
    return false;
  return true;
}

long envDomain() {
  if (const char* d = std::getenv("HELIMAP_DOMAIN")) return std::strtol(d, nullptr, 10);
  return -1;
}

int runMain(int argc, char** argv, const ComponentSpec& spec) {
  std::string config_path, section;
  std::vector<std::string> sets;
  long vehicle = -1;
  long domain = envDomain();
  LogLevel level = LogLevel::kInfo;
  auto need = [&](int& i, const char* flag) -> std::string {
    if (i + 1 >= argc) {
      std::cerr << spec.executable << ": " << flag << " needs a value (see --help)\n";
      std::exit(2);
    }
    return argv[++i];
  };
  auto number = [&](const std::string& v, const char* flag, long lo, long hi) {
    char* end = nullptr;
    const long n = std::strtol(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || n < lo || n > hi) {
      std::cerr << spec.executable << ": " << flag << " expects an integer in [" << lo << ", " << hi << "], got '" << v
                << "'\n";
      std::exit(2);
    }
    return n;
  };
  bool print_config = false;
  HostOptions ho;
  if (const char* c = std::getenv("HELIMAP_MISSION_CLOCK")) ho.clock_from_topic = std::string(c) == "topic";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      usage(spec);
      return 0;
    } else if (a == "--config") {
      config_path = need(i, "--config");
    } else if (a == "--config-section") {
      section = need(i, "--config-section");
    } else if (a == "--set") {
      sets.push_back(need(i, "--set"));
    } else if (a == "--vehicle-id") {
      vehicle = number(need(i, "--vehicle-id"), "--vehicle-id", 0, 1000000);
    } else if (a == "--domain") {
      domain = number(need(i, "--domain"), "--domain", 0, 230);
    } else if (a == "--log-level") {
      const std::string l = need(i, "--log-level");
      if (!parseLogLevel(l, level)) {
        std::cerr << spec.executable << ": --log-level expects debug|info|warn|error, got '" << l << "'\n";
        return 2;
      }
    } else if (a == "--clock") {
      const std::string c = need(i, "--clock");
      if (c != "own" && c != "topic") {
        std::cerr << spec.executable << ": --clock expects own or topic, got '" << c << "'\n";
        return 2;
      }
      ho.clock_from_topic = c == "topic";
    } else if (a == "--clock-wait") {
      ho.clock_wait_s = static_cast<double>(number(need(i, "--clock-wait"), "--clock-wait", 1, 3600));
    } else if (a == "--print-config") {
      print_config = true;
    } else {
      std::cerr << spec.executable << ": unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  if (print_config) {
    std::cout << config::dump(spec.describe);
    return 0;
  }
  if (spec.needs_vehicle_id && vehicle < 1) {
    std::cerr << spec.executable << ": --vehicle-id N (N >= 1) is required\n";
    return 2;
  }
  try {
    std::vector<std::string> warnings;
    config::loadFileWithOverrides(config_path, sets, spec.describe, &warnings, section);
    for (const auto& w : warnings) std::cerr << "warn " << spec.name << ": " << w << "\n";
  } catch (const config::ConfigError& e) {
    std::cerr << "error " << spec.name << ": bad configuration: " << e.what() << "\n";
    return 2;
  }
  ho.vehicle_id = static_cast<uint32_t>(vehicle < 0 ? 0 : vehicle);
  ho.domain = domain;
  ho.level = level;
  return runHosted({spec}, ho);
}

int runHosted(const std::vector<ComponentSpec>& specs, const HostOptions& ho) {
  struct Slot {
    const ComponentSpec* spec;
    std::unique_ptr<Logger> log;
    std::unique_ptr<Context> ctx;
    std::unique_ptr<Component> comp;
    std::unique_ptr<dds::Publication<helimap_msg_Diagnostics>> diag;
  };
  std::atomic<int> exit_code{0};
  // static: the signal thread outlives this frame
  static std::atomic<dds::Executor*> exec_ptr{nullptr};
  static std::atomic<bool> stop_early{false};
  static std::once_flag signals_once;  // one signal thread per process, whatever runs here
  std::call_once(signals_once, [] {
    dds::installShutdownSignals([](int) {
      stop_early = true;
      if (auto* e = exec_ptr.load()) e->requestStop();
    });
  });
  const std::string host_name = specs.size() == 1 ? specs[0].name : std::string("container");
  Logger host_log(host_name + (ho.vehicle_id > 0 ? "." + std::to_string(ho.vehicle_id) : std::string()), ho.level);
  try {
    // before any DDS: a bad spec stops the process without touching the network
    if (const char* cf = std::getenv("HELIMAP_CLOCK_FAULT"); cf && *cf) {
      std::vector<std::string> names;
      for (const auto& sp : specs) names.push_back(sp.name);
      if (const std::string what = applyClockFault(cf, ho.vehicle_id, names); !what.empty())
        host_log.warn("HELIMAP_CLOCK_FAULT (a test's fault injection): this process's " + what);
    }
    dds::Participant participant =
        dds::processParticipant(ho.domain < 0 ? 0 : static_cast<dds_domainid_t>(ho.domain), ho.vehicle_id);
    if (participant.secure())
      host_log.info(std::string("DDS Security on (identity ") + std::getenv("HELIMAP_IDENTITY") + ", partition '" +
                    participant.partitions().write + "')");
    else
      host_log.warn(
          "DDS Security off: HELIMAP_IDENTITY is not set, so any peer on the domain can read and write "
          "this process's topics (docs/security.md)");
    if (ho.clock_from_topic && !adoptMissionClock(participant, ho.clock_wait_s, host_log)) return 1;
    std::unique_ptr<ClockFollower> follower;
    if (steppedTime()) {
      follower = std::make_unique<ClockFollower>(participant);
      host_log.info("stepped mission: the clock follows helimap-launch's steps");
    }
    dds::Executor exec(participant);
    exec_ptr = &exec;
    // declared after the executor: on any exit, also a throw, the components (and threads of
    // theirs that post to the executor) are destroyed before it
    std::vector<Slot> slots;
    // construct, in the given order
    for (const auto& spec : specs) {
      Slot sl;
      sl.spec = &spec;
      sl.log = std::make_unique<Logger>(
          spec.name + (ho.vehicle_id > 0 ? "." + std::to_string(ho.vehicle_id) : std::string()), ho.level);
      sl.ctx = std::make_unique<Context>(Context{participant, spec.name, ho.vehicle_id, *sl.log, [&](int code) {
                                                   exit_code = code;
                                                   exec.requestStop();
                                                 }});
      sl.comp = spec.make(*sl.ctx);
      slots.push_back(std::move(sl));
    }
    // configure, in order
    for (auto& sl : slots) sl.comp->configure(exec);
    std::vector<helimap_msg_Counter> rej, cnt;
    auto publish_diag = [&](Slot& sl) {
      if (participant.secure()) {
        const dds::SecurityEvents se = dds::securityEvents();
        sl.comp->health().set("dds_security_handshake_failed", se.handshake_failed);
        sl.comp->health().set("dds_security_not_allowed", se.not_allowed);
        sl.comp->health().set("dds_security_participant_unmatched", se.participant_unmatched);
      }
      helimap_msg_Diagnostics d{};
      d.component = const_cast<char*>(sl.spec->name.c_str());
      d.vehicle_id = ho.vehicle_id;
      d.stamp_ns = dds::nowNs();
      sl.comp->health().fill(d, rej, cnt);
      sl.diag->write(d);
    };
    for (auto& sl : slots)
      sl.diag = std::make_unique<dds::Publication<helimap_msg_Diagnostics>>(participant, dds::topics::kDiagnostics,
                                                                            dds::Qos::diagnostics());
    exec.every(
        kDiagnosticsPeriod,
        [&] {
          for (auto& sl : slots) publish_diag(sl);
        },
        kDiagnosticsPeriod / 4);  // rides on another clock's wake-up
    if (stop_early) return 0;
    for (auto& sl : slots) sl.comp->activate();
    host_log.info("active (domain " + std::to_string(participant.domain()) + ", " + std::to_string(slots.size()) +
                  (slots.size() == 1 ? " component)" : " components)"));
    exec.spin();
    host_log.info("stopping");
    // deactivate and shut down in reverse order: consumers after producers flushed into them
    for (auto it = slots.rbegin(); it != slots.rend(); ++it) it->comp->deactivate();
    for (auto it = slots.rbegin(); it != slots.rend(); ++it) publish_diag(*it);
    for (auto it = slots.rbegin(); it != slots.rend(); ++it) it->comp->shutdown();
    // destruct in reverse order
    while (!slots.empty()) slots.pop_back();
    exec_ptr = nullptr;
  } catch (const std::exception& e) {
    exec_ptr = nullptr;
    host_log.error(std::string("fatal: ") + e.what());
    return 1;
  }
  return exit_code.load();
}

}  // namespace helimap::runtime

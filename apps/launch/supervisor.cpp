// helimap-launch's supervisor: starts the planned processes (mission.hpp),
// multiplexes their logs, restarts a crashed one by decideExit(), stops them
// in reverse start order and writes summary.json.
#include "helimap/dds/types.hpp"
#include "log_mux.hpp"
#include "metrics.hpp"
#include "mission.hpp"
#include "status_line.hpp"
#include "summary.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

namespace helimap::launch {
namespace fs = std::filesystem;
namespace {

volatile sig_atomic_t g_signal = 0;
void onSignal(int s) {
  g_signal = s;
}
// a stepped mission: SIGUSR1 one more step, SIGUSR2 free run
volatile sig_atomic_t g_steps = 0, g_free = 0;
void onStep(int) {
  g_steps = g_steps + 1;
}
void onFree(int) {
  g_free = 1;
}

double nowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Proc {
  const ProcessSpec* spec;
  PlannedProcess planned;
  int vehicle;
  std::string label;
  pid_t pid = -1;
  int fd = -1;
  std::string partial;
  int restarts = 0;
  double backoff = 0;
  double restart_at = -1;
  double started = 0;
  enum class State { kPending, kRunning, kExited, kStopped, kFailed } state = State::kPending;
  int status = 0;
  double cpu_user = 0, cpu_sys = 0;
  long max_rss_kb = 0;
  std::vector<std::string> argv;
};

// Runs a tool to its end (its output goes to ours); its wait status, or -1.
int runTool(std::vector<std::string> argv) {
  std::cout.flush();
  const pid_t pid = fork();
  if (pid < 0) return -1;
  if (pid == 0) {
    std::vector<char*> a;
    for (auto& s : argv) a.push_back(s.data());
    a.push_back(nullptr);
    execv(a[0], a.data());
    _exit(127);
  }
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  return st;
}

}  // namespace

int run(const Mission& m, const std::string& bin_dir) {
  fs::create_directories(m.out_dir);
  const std::string out_abs = fs::absolute(m.out_dir).string();
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);
  if (m.step_s > 0) {
    struct sigaction st {};
    st.sa_handler = onStep;
    sigaction(SIGUSR1, &st, nullptr);
    struct sigaction fr {};
    fr.sa_handler = onFree;
    sigaction(SIGUSR2, &fr, nullptr);
  }

  char speed_buf[32];
  std::snprintf(speed_buf, sizeof speed_buf, "%.17g", m.speed);
  const std::string speed_s = speed_buf;
  std::string domain =
      m.domain >= 0 ? std::to_string(m.domain) : (std::getenv("HELIMAP_DOMAIN") ? std::getenv("HELIMAP_DOMAIN") : "0");
  std::string uri = std::getenv("CYCLONEDDS_URI") ? std::getenv("CYCLONEDDS_URI") : "";
  if (uri.empty() && !m.dds_uri.empty()) uri = "file://" + fs::absolute(m.dds_uri).string();

  const auto planned = plan(m, bin_dir, out_abs, [](const std::string& f) { return fs::exists(f); });
  // DDS Security: one identity per process (and one for the launcher's own readers), made by
  // helimap-pki when missing; each child gets HELIMAP_IDENTITY (docs/security.md)
  std::map<std::string, std::string> identity_of;
  if (m.security) {
    const std::string pki = fs::absolute(m.pki_dir.empty() ? out_abs + "/pki" : m.pki_dir).string();
    std::vector<std::string> args{bin_dir + "/helimap-pki",   "mission",          pki, "--days",
                                  std::to_string(m.pki_days), "launcher=launcher"};
    for (const auto& pp : planned) args.push_back(pp.label + "=" + identityRole(m, pp));
    const int st = runTool(args);
    if (st != 0)
      throw std::runtime_error("helimap-pki could not make the mission's identities in " + pki + " (status " +
                               std::to_string(st) + ")");
    for (const auto& pp : planned) identity_of[pp.label] = pki + "/identities/" + pp.label;
    setenv("HELIMAP_IDENTITY", (pki + "/identities/launcher").c_str(), 1);
    std::cout << "[launch] DDS Security on: " << planned.size() << " identities in " << pki << "\n";
  } else {
    unsetenv("HELIMAP_IDENTITY");
    std::cout << "[launch] WARNING: DDS Security is OFF (mission security.enabled: false): any peer on the domain "
                 "can read every map and write deltas, grants and scans. Use it only on an isolated network.\n";
  }
  // the epoch once the identities exist (helimap-pki may take seconds): mission time 0 is 0.5 s from
  // now; under simulated time 3 s (real): the processes start and match in real time, and a start
  // delay of 1.5 mission seconds is only 0.15 s at --speed 10
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  const long long head_start = m.speed == 1.0 ? 500'000'000LL : 3'000'000'000LL;
  const long long epoch = static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec + head_start;
  const std::string epoch_s = std::to_string(epoch);
  // a stepped mission's clock: mission = min((real - run_epoch) * speed, until_ns); a step moves both
  long long run_epoch = epoch;
  long long until_ns = m.step_s > 0 ? 0 : std::numeric_limits<long long>::max();
  std::vector<Proc> procs;
  for (const auto& pp : planned) {
    Proc p;
    p.spec = &m.processes[pp.spec];
    p.vehicle = pp.vehicle;
    p.label = pp.label;
    p.argv = pp.argv;
    p.planned = pp;
    p.backoff = m.backoff_s;
    procs.push_back(std::move(p));
  }
  LineMux mux;

  // on a terminal, one status line under the logs, refreshed in place (HELIMAP_NO_STATUS=1: none)
  const bool status_on = isatty(STDOUT_FILENO) && !std::getenv("HELIMAP_NO_STATUS");
  std::string shown_status;
  auto out = [&](const std::string& line) {
    if (status_on) std::cout << "\r\033[K";
    std::cout << line << "\n";
    if (status_on && !shown_status.empty()) std::cout << shown_status;
  };
  auto say = [&](const std::string& msg) {
    out("[launch] " + msg);
    std::cout.flush();
  };
  if (m.speed != 1.0) say("simulated time: the mission clock runs at " + speed_s + "x real time");

  auto start = [&](Proc& p) -> bool {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) {
      say("cannot create a pipe: " + std::string(std::strerror(errno)));
      return false;
    }
    const pid_t pid = fork();
    if (pid < 0) {
      say("cannot fork: " + std::string(std::strerror(errno)));
      return false;
    }
    if (pid == 0) {
      setpgid(0, 0);
      prctl(PR_SET_PDEATHSIG, SIGTERM);
      dup2(fds[1], 1);
      dup2(fds[1], 2);
      setenv("HELIMAP_MISSION_EPOCH_NS", epoch_s.c_str(), 1);
      setenv("HELIMAP_MISSION_SPEED", speed_s.c_str(), 1);
      if (m.step_s > 0) {
        // the run of the clock the child starts into (it follows the later steps on helimap/clock)
        setenv("HELIMAP_MISSION_CLOCK", "follow", 1);
        setenv("HELIMAP_MISSION_EPOCH_NS", std::to_string(run_epoch).c_str(), 1);
        setenv("HELIMAP_MISSION_UNTIL_NS", std::to_string(until_ns).c_str(), 1);
      }
      setenv("HELIMAP_DOMAIN", domain.c_str(), 1);
      if (!uri.empty()) setenv("CYCLONEDDS_URI", uri.c_str(), 1);
      if (auto it = identity_of.find(p.label); it != identity_of.end())
        setenv("HELIMAP_IDENTITY", it->second.c_str(), 1);
      else
        unsetenv("HELIMAP_IDENTITY");
      std::vector<char*> a;
      for (auto& s : p.argv) a.push_back(s.data());
      a.push_back(nullptr);
      sigset_t none;
      sigemptyset(&none);
      sigprocmask(SIG_SETMASK, &none, nullptr);
      execv(a[0], a.data());
      const std::string err = "exec " + p.argv[0] + " failed: " + std::strerror(errno) + "\n";
      if (write(1, err.data(), err.size()) < 0) {
      }
      _exit(127);
    }
    close(fds[1]);
    fcntl(fds[0], F_SETFL, O_NONBLOCK);
    p.pid = pid;
    p.fd = fds[0];
    p.state = Proc::State::kRunning;
    p.started = nowS();
    say("started " + p.label + " (pid " + std::to_string(pid) + ")");
    return true;
  };

  auto drain = [&](Proc& p, bool final) {
    if (p.fd < 0) return;
    char buf[8192];
    for (;;) {
      const ssize_t n = read(p.fd, buf, sizeof buf);
      if (n > 0) {
        for (const auto& l : mux.feed(p.label, buf, static_cast<size_t>(n))) out(l);
        continue;
      }
      if (n == 0 || final) {
        for (const auto& l : mux.flush(p.label)) out(l);
        if (n == 0) {
          close(p.fd);
          p.fd = -1;
        }
      }
      break;
    }
    std::cout.flush();
  };

  int exit_code = 0;
  std::string failure;
  bool stopping = false;

  auto reap = [&]() {
    for (;;) {
      int status = 0;
      rusage ru{};
      const pid_t pid = wait4(-1, &status, WNOHANG, &ru);
      if (pid <= 0) break;
      auto it = std::find_if(procs.begin(), procs.end(), [&](const Proc& p) { return p.pid == pid; });
      if (it == procs.end()) continue;
      Proc& p = *it;
      drain(p, true);
      p.cpu_user += ru.ru_utime.tv_sec + ru.ru_utime.tv_usec * 1e-6;
      p.cpu_sys += ru.ru_stime.tv_sec + ru.ru_stime.tv_usec * 1e-6;
      p.max_rss_kb = std::max(p.max_rss_kb, ru.ru_maxrss);
      p.pid = -1;
      p.status = status;
      const auto d = decideExit(status, stopping, nowS() - p.started, p.restarts, m, *p.spec, p.backoff);
      switch (d.kind) {
        case ExitDecision::Kind::kStopped:
          p.state = Proc::State::kStopped;
          say(p.label + " stopped (" + d.how + ")");
          continue;
        case ExitDecision::Kind::kFinished:
          p.state = Proc::State::kExited;
          say(p.label + " finished");
          continue;
        case ExitDecision::Kind::kCannotStart:
          p.state = Proc::State::kFailed;
          failure = p.label + " cannot start (" + d.how + "; " + p.argv[0] + ": " + d.why + ")";
          exit_code = 2;
          continue;
        case ExitDecision::Kind::kGiveUp:
          p.state = Proc::State::kFailed;
          failure =
              p.label + " " + d.how + " and keeps crashing: gave up after " + std::to_string(p.restarts) + " restarts";
          exit_code = 3;
          continue;
        case ExitDecision::Kind::kRestart:
          break;
      }
      ++p.restarts;
      p.restart_at = nowS() + d.delay_s;
      say(p.label + " " + d.how + "; restart " + std::to_string(p.restarts) + "/" + std::to_string(m.max_restarts) +
          " in " + std::to_string(d.delay_s).substr(0, 4) + " s");
      p.backoff = d.next_backoff_s;
      p.state = Proc::State::kPending;
    }
  };

  auto pump = [&](double seconds) {
    const double until = nowS() + seconds;
    do {
      std::vector<pollfd> pf;
      std::vector<Proc*> who;
      for (auto& p : procs)
        if (p.fd >= 0) {
          pf.push_back({p.fd, POLLIN, 0});
          who.push_back(&p);
        }
      const int ms = static_cast<int>(std::clamp((until - nowS()) * 1000, 0.0, 50.0));
      if (!pf.empty())
        poll(pf.data(), pf.size(), ms);
      else
        usleep(static_cast<useconds_t>(ms * 1000));
      for (size_t i = 0; i < pf.size(); ++i)
        if (pf[i].revents) drain(*who[i], false);
      reap();
    } while (nowS() < until);
  };

  say("mission '" + m.name + "': " + std::to_string(procs.size()) + " processes, " + std::to_string(m.vehicles.size()) +
      " vehicles, domain " + domain + ", out " + out_abs);
  for (auto& p : procs) {
    if (!start(p)) {
      failure = "cannot start " + p.label;
      exit_code = 2;
      break;
    }
    pump(0.05);
  }
  const double t0 = nowS();
  double ended_at = -1;
  bool timed_out = false;
  // the status line's readers: a participant of the mission's own domain
  struct StatusReaders {
    dds::Participant p;
    dds::Subscription<helimap_msg_Diagnostics> diag;
    dds::Subscription<helimap_msg_MapStats> stats;
    dds::Subscription<helimap_msg_LockGrant> grants;
    explicit StatusReaders(int d)
        : p(dds::processParticipant(static_cast<dds_domainid_t>(d), 0)),
          diag(p, dds::topics::kDiagnostics, dds::Qos::diagnostics()),
          stats(p, dds::topics::kMapStats, dds::profiles::stats()),
          grants(p, dds::topics::kLockGrant, dds::profiles::lock()) {}
  };
  std::unique_ptr<StatusReaders> readers;
  // the readers also gather the latency figures of the summary; HELIMAP_NO_STATUS=1: neither
  if (!std::getenv("HELIMAP_NO_STATUS")) {
    try {
      if (!uri.empty()) setenv("CYCLONEDDS_URI", uri.c_str(), 1);
      readers = std::make_unique<StatusReaders>(std::stoi(domain));
    } catch (const std::exception& e) {
      say(std::string("no status line: ") + e.what());
    }
  }
  // the mission clock for tools, tests and users' processes (helimap/clock), on the readers' participant
  std::unique_ptr<dds::Publication<helimap_msg_MissionClock>> clock_pub;
  if (readers) {
    try {
      clock_pub = std::make_unique<dds::Publication<helimap_msg_MissionClock>>(readers->p, dds::topics::kClock,
                                                                               dds::profiles::clock());
    } catch (const std::exception& e) {
      say(std::string("no mission clock topic: ") + e.what());
    }
  }
  double clock_at = 0;
  auto realNs = [] {
    timespec now{};
    clock_gettime(CLOCK_REALTIME, &now);
    return static_cast<long long>(now.tv_sec) * 1000000000LL + now.tv_nsec;
  };
  auto missionAt = [&](long long real) {
    const double v = static_cast<double>(real - run_epoch) * m.speed;
    return std::min(static_cast<long long>(std::llround(std::clamp(v, -9.0e18, 9.0e18))), until_ns);
  };
  auto publishClock = [&](bool now_please = false) {
    if (!clock_pub || (!now_please && nowS() - clock_at < 0.1)) return;
    clock_at = nowS();
    const long long real = realNs();
    helimap_msg_MissionClock c{};
    c.epoch_realtime_ns = run_epoch;
    c.speed = m.speed;
    c.mission_ns = missionAt(real);
    c.stepped = m.step_s > 0 ? 1 : 0;
    c.until_mission_ns = m.step_s > 0 ? until_ns : 0;
    try {
      clock_pub->write(c);
    } catch (const std::exception& e) {
      say(std::string("mission clock: ") + e.what());
      clock_pub.reset();
    }
  };
  Glance glance;
  LatencyTable latency;
  // the maps' sizes as MapStats last told them (map_id 0: shared), for metrics.csv
  struct MapFigures {
    uint64_t leaves = 0, memory_bytes = 0;
  };
  std::map<uint32_t, MapFigures> map_figures;
  double status_at = 0;
  auto refreshStatus = [&](bool force = false) {
    if (!readers || (!force && nowS() - status_at < 0.5)) return;
    status_at = nowS();
    const double now = nowS();
    // only what this mission's own processes may say: a vehicle id it launched (0: the site), from a
    // writer that may speak for it (docs/security.md); anything else would grow the tables with made-up ids
    const auto ours = [&](const auto& reader, const dds_sample_info_t& info, uint32_t id) {
      if (id != 0 && std::find(m.vehicles.begin(), m.vehicles.end(), static_cast<int>(id)) == m.vehicles.end())
        return false;
      return id == 0 ? dds::writerIsSite(reader, info, readers->p.secure())
                     : dds::writerMayClaim(reader, info, id, readers->p.secure());
    };
    readers->diag.take([&](const helimap_msg_Diagnostics& d, const dds_sample_info_t& info) {
      if (!ours(readers->diag, info, d.vehicle_id) || d.counters._length > 4096) return;
      const std::string comp = d.component ? d.component : "";
      if (comp == "scanner_driver") glance.driverSamples(d.vehicle_id, d.samples_out, now);
      if (comp == "local_mapper" || comp == "map_merger")
        for (const auto& c : dds::view<helimap_msg_Counter>(d.counters)) {
          if (!c.name) continue;
          if (comp == "local_mapper")
            latency.localMapper(d.vehicle_id, c.name, c.value);
          else
            latency.merger(c.name, c.value);
        }
    });
    readers->stats.take([&](const helimap_msg_MapStats& s, const dds_sample_info_t& info) {
      if (!ours(readers->stats, info, s.map_id)) return;
      map_figures[s.map_id] = {s.leaves, s.memory_bytes};
      if (s.map_id == 0) {
        glance.sharedLeaves(s.leaves);
        for (const auto& c : dds::view<helimap_msg_VehicleContribution>(s.contributions))
          if (std::find(m.vehicles.begin(), m.vehicles.end(), static_cast<int>(c.vehicle_id)) != m.vehicles.end())
            glance.deltasApplied(c.vehicle_id, c.deltas_applied, now);
      } else {
        glance.vehicleLeaves(s.map_id, s.leaves);
      }
    });
    readers->grants.take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t& info) {
      if (!ours(readers->grants, info, 0)) return;  // only the site's merger grants
      if (g.status == helimap_msg_LOCK_GRANTED) glance.lock(g.requester_id);
      if (g.status == helimap_msg_LOCK_RELEASED || g.status == helimap_msg_LOCK_EXPIRED) glance.lock(0);
    });
    if (!status_on) return;
    shown_status = glance.line(now - t0, now);
    std::cout << "\r\033[K" << shown_status << std::flush;
  };
  if (m.step_s > 0)
    say("stepped mission: the clock stands at 0; each SIGUSR1 to pid " + std::to_string(getpid()) + " runs it " +
        std::to_string(m.step_s) + " mission seconds, SIGUSR2 lets it run free");
  // a step: the clock resumes from where it stands (until_ns) now, to until_ns + step
  auto stepClock = [&](bool free_run) {
    const long long real = realNs();
    if (!free_run && missionAt(real) < until_ns) {  // still running: the step is added to this run
      until_ns += static_cast<long long>(std::llround(m.step_s * 1e9));
      say("step: the clock runs on to " + std::to_string(until_ns / 1e9) + " s");
      publishClock(true);
      return;
    }
    const long long from = free_run ? missionAt(real) : until_ns;
    run_epoch = real - static_cast<long long>(std::llround(static_cast<double>(from) / m.speed));
    until_ns =
        free_run ? std::numeric_limits<long long>::max() : from + static_cast<long long>(std::llround(m.step_s * 1e9));
    say(free_run ? "the clock runs free from mission time " + std::to_string(from / 1e9) + " s"
                 : "step: the clock runs from " + std::to_string(from / 1e9) + " s to " +
                       std::to_string(until_ns / 1e9) + " s");
    publishClock(true);
  };
  // every second: each process' CPU and memory, each map's size (metrics.hpp); an earlier
  // mission's histograms in the same directory are not this one's
  std::error_code stale;
  fs::remove(fs::path(out_abs) / "latency_hist.csv", stale);
  fs::remove(fs::path(out_abs) / "metrics.csv", stale);
  MetricsLog metrics((fs::path(out_abs) / "metrics.csv").string());
  if (!metrics.ok()) say("cannot write " + (fs::path(out_abs) / "metrics.csv").string() + ": no metrics over time");
  double metrics_at = -1;
  auto sampleMetrics = [&] {
    if (!metrics.ok() || (metrics_at >= 0 && nowS() - metrics_at < 1.0)) return;
    metrics_at = nowS();
    const double t = static_cast<double>(missionAt(realNs())) * 1e-9;
    metrics.row(t, "launch", "wall_s", nowS() - t0);  // CPU shares are per wall second (a mission may run at --speed)
    for (const auto& p : procs) {
      double cpu = p.cpu_user + p.cpu_sys;  // the incarnations that ended
      long rss = 0;
      if (p.pid > 0)
        if (const auto u = procUsage(p.pid)) cpu += u->cpu_s, rss = u->rss_kb;
      if (p.pid <= 0 && p.state == Proc::State::kPending && p.restarts == 0) continue;  // not started yet
      metrics.row(t, p.label, "cpu_s", cpu);
      metrics.row(t, p.label, "rss_kb", static_cast<double>(rss), true);
    }
    for (const auto& [id, f] : map_figures) {
      const std::string name = id == 0 ? "map:shared" : "map:" + std::to_string(id);
      metrics.row(t, name, "leaves", static_cast<double>(f.leaves), true);
      metrics.row(t, name, "memory_bytes", static_cast<double>(f.memory_bytes), true);
    }
    metrics.flush();
  };
  int steps_done = 0;
  while (exit_code == 0 && !g_signal) {
    pump(0.1);
    refreshStatus();
    sampleMetrics();
    if (m.step_s > 0 && until_ns != std::numeric_limits<long long>::max()) {
      if (g_free) {
        stepClock(true);
      } else if (g_steps > steps_done) {
        ++steps_done;
        stepClock(false);
      }
    }
    publishClock();
    for (auto& p : procs)
      if (p.state == Proc::State::kPending && p.restart_at >= 0 && nowS() >= p.restart_at) {
        p.restart_at = -1;
        if (!start(p)) {
          failure = "cannot restart " + p.label;
          exit_code = 2;
        }
      }
    bool any_ender = false, all_done = true;
    for (const auto& p : procs)
      if (p.spec->ends_mission) {
        any_ender = true;
        all_done = all_done && p.state == Proc::State::kExited;
      }
    if (any_ender && all_done && ended_at < 0) {
      ended_at = nowS();
      say("mission complete; draining for " + std::to_string(m.drain_s).substr(0, 4) + " s");
    }
    if (ended_at >= 0 && nowS() - ended_at >= m.drain_s) break;
    if (m.max_duration_s > 0 && nowS() - t0 > m.max_duration_s) {
      timed_out = true;
      break;
    }
    if (!any_ender && std::all_of(procs.begin(), procs.end(), [](const Proc& p) {
          return p.state == Proc::State::kExited || p.state == Proc::State::kFailed;
        }))
      break;
  }
  if (status_on && !shown_status.empty()) {
    shown_status.clear();
    std::cout << "\r\033[K";
  }
  if (g_signal) say(std::string("received ") + strsignal(g_signal) + ": stopping");
  if (timed_out) say("max_duration_s reached: stopping");
  if (!failure.empty()) say("error: " + failure + "; stopping the mission");

  // Stop in reverse start order (sources first, the merger last), so every
  // stage can flush into the next one.
  stopping = true;
  for (auto it = m.processes.rbegin(); it != m.processes.rend(); ++it) {
    std::vector<Proc*> group;
    for (auto& p : procs)
      if (p.spec == &*it && p.pid > 0) group.push_back(&p);
    if (group.empty()) continue;
    for (auto* p : group) kill(p->pid, SIGTERM);
    const double deadline = nowS() + m.stop_timeout_s;
    while (nowS() < deadline && std::any_of(group.begin(), group.end(), [](Proc* p) { return p->pid > 0; })) {
      pump(0.05);
    }
    for (auto* p : group)
      if (p->pid > 0) {
        say(p->label + " did not stop in " + std::to_string(m.stop_timeout_s).substr(0, 4) + " s: SIGKILL");
        kill(p->pid, SIGKILL);
      }
    pump(0.2);
  }
  for (auto& p : procs) drain(p, true);
  refreshStatus(true);  // the components' last Diagnostics, sent as they stopped
  readers.reset();

  // summary
  std::vector<ProcessRecord> records;
  for (const auto& p : procs)
    records.push_back({p.label, p.restarts, p.cpu_user, p.cpu_sys, p.max_rss_kb,
                       p.state == Proc::State::kFailed    ? "failed"
                       : p.state == Proc::State::kStopped ? "stopped"
                                                          : "finished"});
  if (!latency.empty()) std::ofstream(fs::path(out_abs) / "latency_hist.csv") << latency.histogramCsv();
  std::ofstream(fs::path(out_abs) / "summary.json")
      << summaryJson(m.name, nowS() - t0, records, latency.json(), m.security ? 1 : 0);
  std::cout << "[launch] processes:\n";
  for (const auto& p : procs) {
    char line[256];
    std::snprintf(line, sizeof line, "  %-20s cpu %7.2f s  rss %6ld MB  restarts %d\n", p.label.c_str(),
                  p.cpu_user + p.cpu_sys, p.max_rss_kb / 1024, p.restarts);
    std::cout << line;
  }
  if (!latency.empty()) {
    std::cout << "[launch] latency (from each sample's stamp):\n";
    for (const auto& l : latency.lines()) std::cout << "  " << l << "\n";
  }
  say("summary written to " + (fs::path(out_abs) / "summary.json").string());
  if (!failure.empty()) {
    std::cerr << "helimap-launch: error: " << failure << "\n";
    return exit_code ? exit_code : 1;
  }
  if (timed_out) return 4;
  if (g_signal) return 130;
  return exit_code;
}

}  // namespace helimap::launch

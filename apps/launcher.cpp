#include "launcher.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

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
#include <map>
#include <sstream>
#include <stdexcept>

#include "helimap/tools/tools.hpp"

namespace helimap::launch {
namespace {

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw std::runtime_error(file + ": key '" + key + "': " + what);
}

void onlyKeys(const YAML::Node& n, const std::string& file, const std::string& where,
              std::initializer_list<const char*> keys) {
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (std::none_of(keys.begin(), keys.end(), [&](const char* a) { return k == a; })) {
      std::string list;
      for (const char* a : keys) list += (list.empty() ? "" : ", ") + std::string(a);
      bad(file, where + k, "unknown key (expected one of: " + list + ")");
    }
  }
}

template <class T>
T scalar(const YAML::Node& n, const std::string& file, const std::string& key, const char* what) {
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    bad(file, key, std::string("expected ") + what);
  }
}

std::vector<std::string> strings(const YAML::Node& n, const std::string& file, const std::string& key) {
  std::vector<std::string> v;
  if (!n) return v;
  if (!n.IsSequence()) bad(file, key, "expected a list of strings");
  for (const auto& e : n) v.push_back(scalar<std::string>(e, file, key, "a string"));
  return v;
}

std::string subst(std::string s, int vehicle, const std::string& out) {
  auto rep = [&](const std::string& from, const std::string& to) {
    for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size())) s.replace(p, from.size(), to);
  };
  rep("{vehicle}", std::to_string(vehicle));
  rep("{out}", out);
  return s;
}

volatile sig_atomic_t g_signal = 0;
void onSignal(int s) { g_signal = s; }

double nowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Proc {
  const ProcessSpec* spec;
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

}  // namespace

Mission loadMission(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw std::runtime_error(path + ": cannot open the mission file");
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": not valid YAML: " + e.what());
  }
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a YAML map at the top level");
  onlyKeys(root, path, "", {"name", "description", "vehicles", "domain", "dds", "restart", "stop_timeout_s", "drain_s",
                            "max_duration_s", "out_dir", "post_process", "pictures", "per_vehicle", "site"});
  Mission m;
  m.file = path;
  m.name = root["name"] ? scalar<std::string>(root["name"], path, "name", "a string") : path;
  if (root["vehicles"]) {
    const YAML::Node v = root["vehicles"];
    if (v.IsScalar()) {
      const int n = scalar<int>(v, path, "vehicles", "a count or a list of ids");
      if (n < 0 || n > 64) bad(path, "vehicles", "expected 0..64 vehicles");
      for (int i = 1; i <= n; ++i) m.vehicles.push_back(i);
    } else if (v.IsSequence()) {
      for (const auto& e : v) {
        const int id = scalar<int>(e, path, "vehicles", "a list of positive ids");
        if (id < 1) bad(path, "vehicles", "vehicle ids must be >= 1");
        m.vehicles.push_back(id);
      }
    } else {
      bad(path, "vehicles", "expected a count or a list of ids");
    }
  }
  if (root["domain"]) m.domain = scalar<int>(root["domain"], path, "domain", "an integer 0..230");
  if (root["dds"]) m.dds_uri = scalar<std::string>(root["dds"], path, "dds", "a path");
  if (const YAML::Node r = root["restart"]) {
    onlyKeys(r, path, "restart.", {"max_restarts", "backoff_s", "backoff_max_s"});
    if (r["max_restarts"]) m.max_restarts = scalar<int>(r["max_restarts"], path, "restart.max_restarts", "an integer");
    if (r["backoff_s"]) m.backoff_s = scalar<double>(r["backoff_s"], path, "restart.backoff_s", "a number");
    if (r["backoff_max_s"]) m.backoff_max_s = scalar<double>(r["backoff_max_s"], path, "restart.backoff_max_s", "a number");
  }
  if (root["stop_timeout_s"]) m.stop_timeout_s = scalar<double>(root["stop_timeout_s"], path, "stop_timeout_s", "a number");
  if (root["drain_s"]) m.drain_s = scalar<double>(root["drain_s"], path, "drain_s", "a number");
  if (root["max_duration_s"]) m.max_duration_s = scalar<double>(root["max_duration_s"], path, "max_duration_s", "a number");
  if (root["out_dir"]) m.out_dir = scalar<std::string>(root["out_dir"], path, "out_dir", "a path");
  if (root["post_process"]) m.post_process = scalar<bool>(root["post_process"], path, "post_process", "true or false");
  if (const YAML::Node p = root["pictures"]) {
    onlyKeys(p, path, "pictures.", {"world", "flights"});
    if (p["world"]) m.picture_world = scalar<std::string>(p["world"], path, "pictures.world", "a path");
    if (p["flights"]) m.picture_flights = scalar<std::string>(p["flights"], path, "pictures.flights", "a path pattern");
  }
  auto procs = [&](const char* key, bool per_vehicle) {
    const YAML::Node list = root[key];
    if (!list) return;
    if (!list.IsSequence()) bad(path, key, "expected a list of processes");
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string at = std::string(key) + "[" + std::to_string(i) + "].";
      const YAML::Node p = list[i];
      if (!p.IsMap()) bad(path, at, "expected a map");
      onlyKeys(p, path, at, {"name", "exe", "config", "set", "args", "ends_mission", "restart"});
      ProcessSpec s;
      s.per_vehicle = per_vehicle;
      if (!p["name"] || !p["exe"]) bad(path, at + "name", "every process needs a name and an exe");
      s.name = scalar<std::string>(p["name"], path, at + "name", "a string");
      s.exe = scalar<std::string>(p["exe"], path, at + "exe", "a string");
      if (p["config"]) s.config = scalar<std::string>(p["config"], path, at + "config", "a path");
      s.set = strings(p["set"], path, at + "set");
      s.args = strings(p["args"], path, at + "args");
      if (p["ends_mission"]) s.ends_mission = scalar<bool>(p["ends_mission"], path, at + "ends_mission", "true or false");
      if (p["restart"]) s.restart = scalar<bool>(p["restart"], path, at + "restart", "true or false");
      m.processes.push_back(s);
    }
  };
  procs("site", false);
  procs("per_vehicle", true);
  if (m.processes.empty()) throw std::runtime_error(path + ": no processes (site: / per_vehicle:)");
  return m;
}

int run(const Mission& m, const std::string& bin_dir) {
  namespace fs = std::filesystem;
  fs::create_directories(m.out_dir);
  const std::string out_abs = fs::absolute(m.out_dir).string();
  struct sigaction sa {};
  sa.sa_handler = onSignal;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  const long long epoch = static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec + 500'000'000LL;
  const std::string epoch_s = std::to_string(epoch);
  std::string domain = m.domain >= 0 ? std::to_string(m.domain) : (std::getenv("HELIMAP_DOMAIN") ? std::getenv("HELIMAP_DOMAIN") : "0");
  std::string uri = std::getenv("CYCLONEDDS_URI") ? std::getenv("CYCLONEDDS_URI") : "";
  if (uri.empty() && !m.dds_uri.empty()) uri = "file://" + fs::absolute(m.dds_uri).string();

  std::vector<Proc> procs;
  for (const auto& s : m.processes) {
    const std::vector<int> ids = s.per_vehicle ? m.vehicles : std::vector<int>{0};
    for (int v : ids) {
      Proc p;
      p.spec = &s;
      p.vehicle = v;
      p.label = s.name + (v > 0 ? "." + std::to_string(v) : "");
      std::string exe = s.exe;
      if (exe.find('/') == std::string::npos && fs::exists(fs::path(bin_dir) / exe)) exe = (fs::path(bin_dir) / exe).string();
      p.argv.push_back(exe);
      if (!s.config.empty()) {
        p.argv.push_back("--config");
        p.argv.push_back(subst(s.config, v, out_abs));
      }
      if (v > 0) {
        p.argv.push_back("--vehicle-id");
        p.argv.push_back(std::to_string(v));
      }
      for (const auto& kv : s.set) {
        p.argv.push_back("--set");
        p.argv.push_back(subst(kv, v, out_abs));
      }
      for (const auto& a : s.args) p.argv.push_back(subst(a, v, out_abs));
      p.backoff = m.backoff_s;
      procs.push_back(std::move(p));
    }
  }

  auto say = [&](const std::string& msg) {
    std::cout << "[launch] " << msg << std::endl;
  };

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
      setenv("HELIMAP_DOMAIN", domain.c_str(), 1);
      if (!uri.empty()) setenv("CYCLONEDDS_URI", uri.c_str(), 1);
      std::vector<char*> a;
      for (auto& s : p.argv) a.push_back(s.data());
      a.push_back(nullptr);
      sigset_t none;
      sigemptyset(&none);
      sigprocmask(SIG_SETMASK, &none, nullptr);
      execv(a[0], a.data());
      const std::string err = "exec " + p.argv[0] + " failed: " + std::strerror(errno) + "\n";
      if (write(1, err.data(), err.size()) < 0) {}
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
        p.partial.append(buf, static_cast<size_t>(n));
        size_t pos;
        while ((pos = p.partial.find('\n')) != std::string::npos) {
          std::cout << "[" << p.label << "] " << p.partial.substr(0, pos) << "\n";
          p.partial.erase(0, pos + 1);
        }
        continue;
      }
      if (n == 0 || final) {
        if (!p.partial.empty()) std::cout << "[" << p.label << "] " << p.partial << "\n";
        p.partial.clear();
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
      const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
      const std::string how = WIFEXITED(status) ? "exited with status " + std::to_string(WEXITSTATUS(status))
                                                : "killed by signal " + std::to_string(WTERMSIG(status)) + " (" +
                                                      strsignal(WTERMSIG(status)) + ")";
      if (stopping) {
        p.state = Proc::State::kStopped;
        say(p.label + " stopped (" + how + ")");
        continue;
      }
      if (clean) {
        p.state = Proc::State::kExited;
        say(p.label + " finished");
        continue;
      }
      if (WIFEXITED(status) && (WEXITSTATUS(status) == 127 || WEXITSTATUS(status) == 2) && nowS() - p.started < 5) {
        p.state = Proc::State::kFailed;
        failure = p.label + " cannot start (" + how + ("; " + p.argv[0]) +
                  (WEXITSTATUS(status) == 2 ? ": bad command line or configuration, see its log" : ": not executable") + ")";
        exit_code = 2;
        continue;
      }
      if (!p.spec->restart || p.restarts >= m.max_restarts) {
        p.state = Proc::State::kFailed;
        failure = p.label + " " + how + " and keeps crashing: gave up after " + std::to_string(p.restarts) + " restarts";
        exit_code = 3;
        continue;
      }
      ++p.restarts;
      p.restart_at = nowS() + p.backoff;
      say(p.label + " " + how + "; restart " + std::to_string(p.restarts) + "/" + std::to_string(m.max_restarts) +
          " in " + std::to_string(p.backoff).substr(0, 4) + " s");
      p.backoff = std::min(p.backoff * 2, m.backoff_max_s);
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
  while (exit_code == 0 && !g_signal) {
    pump(0.1);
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
      if (g_signal == SIGINT && false) break;
    }
    for (auto* p : group)
      if (p->pid > 0) {
        say(p->label + " did not stop in " + std::to_string(m.stop_timeout_s).substr(0, 4) + " s: SIGKILL");
        kill(p->pid, SIGKILL);
      }
    pump(0.2);
  }
  for (auto& p : procs) drain(p, true);

  // summary
  std::ostringstream js;
  js << "{\n  \"mission\": \"" << m.name << "\",\n  \"wall_s\": " << (nowS() - t0) << ",\n  \"processes\": [\n";
  for (size_t i = 0; i < procs.size(); ++i) {
    const auto& p = procs[i];
    js << "    {\"name\": \"" << p.label << "\", \"restarts\": " << p.restarts << ", \"cpu_user_s\": " << p.cpu_user
       << ", \"cpu_sys_s\": " << p.cpu_sys << ", \"max_rss_kb\": " << p.max_rss_kb << ", \"state\": \""
       << (p.state == Proc::State::kFailed ? "failed" : p.state == Proc::State::kStopped ? "stopped" : "finished") << "\"}"
       << (i + 1 < procs.size() ? ",\n" : "\n");
  }
  js << "  ],\n";
  std::string maps_json = "  \"maps\": []\n";
  if (m.post_process && failure.empty()) {
    try {
      maps_json = tools::postProcessMission(out_abs, m.vehicles, m.picture_world, m.picture_flights);
    } catch (const std::exception& e) {
      say(std::string("post-processing failed: ") + e.what());
      if (exit_code == 0) exit_code = 1;
    }
  }
  js << maps_json << "}\n";
  std::ofstream(fs::path(out_abs) / "summary.json") << js.str();
  std::cout << "[launch] processes:\n";
  for (const auto& p : procs) {
    char line[256];
    std::snprintf(line, sizeof line, "  %-20s cpu %7.2f s  rss %6ld MB  restarts %d\n", p.label.c_str(), p.cpu_user + p.cpu_sys,
                  p.max_rss_kb / 1024, p.restarts);
    std::cout << line;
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

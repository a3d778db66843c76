#include "mission.hpp"

#include "helimap/config/yaml_checked.hpp"

#include <yaml-cpp/yaml.h>

#include <sys/wait.h>
#include <algorithm>
#include <filesystem>
#include <set>
#include <stdexcept>

#include <cstring>

namespace helimap::launch {
namespace {

[[noreturn]] void bad(const std::string& file, const std::string& key, const std::string& what) {
  throw std::runtime_error(file + ": key '" + key + "': " + what);
}

void onlyKeys(const YAML::Node& n, const std::string& file, const std::string& where,
              std::initializer_list<const char*> keys) {
  for (const auto& kv : n) {
    if (!kv.first.IsScalar()) bad(file, where + "?", "a key must be a plain word, not a list or a map");
    const std::string k = kv.first.Scalar();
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

}  // namespace

Mission loadMission(const std::string& path);

namespace {
Mission loadMissionUnchecked(const std::string& path);
}

Mission loadMission(const std::string& path) {
  try {
    return loadMissionUnchecked(path);
  } catch (const YAML::Exception& e) {
    // anything the key-by-key checks did not name
    throw std::runtime_error(path + ": " + e.what());
  }
}

namespace {
Mission loadMissionUnchecked(const std::string& path) {
  YAML::Node root;
  if (std::filesystem::is_directory(path)) throw std::runtime_error(path + ": is a directory, not a mission file");
  root = config::loadYamlFile(path);  // a regular file; keys plain and unique
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a YAML map at the top level");
  onlyKeys(root, path, "",
           {"name", "description", "vehicles", "domain", "dds", "restart", "stop_timeout_s", "drain_s",
            "max_duration_s", "out_dir", "per_vehicle", "site", "security", "speed"});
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
    if (r["backoff_max_s"])
      m.backoff_max_s = scalar<double>(r["backoff_max_s"], path, "restart.backoff_max_s", "a number");
  }
  if (root["stop_timeout_s"])
    m.stop_timeout_s = scalar<double>(root["stop_timeout_s"], path, "stop_timeout_s", "a number");
  if (root["drain_s"]) m.drain_s = scalar<double>(root["drain_s"], path, "drain_s", "a number");
  if (root["max_duration_s"])
    m.max_duration_s = scalar<double>(root["max_duration_s"], path, "max_duration_s", "a number");
  if (root["speed"]) m.speed = scalar<double>(root["speed"], path, "speed", "a number");
  if (root["out_dir"]) m.out_dir = scalar<std::string>(root["out_dir"], path, "out_dir", "a path");
  if (const YAML::Node sec = root["security"]) {
    if (!sec.IsMap()) bad(path, "security", "expected a map {enabled, pki_dir, days}");
    onlyKeys(sec, path, "security.", {"enabled", "pki_dir", "days"});
    if (sec["enabled"]) m.security = scalar<bool>(sec["enabled"], path, "security.enabled", "true or false");
    if (sec["pki_dir"]) m.pki_dir = scalar<std::string>(sec["pki_dir"], path, "security.pki_dir", "a path");
    if (sec["days"]) m.pki_days = scalar<int>(sec["days"], path, "security.days", "a whole number of days");
  }
  auto procs = [&](const char* key, bool per_vehicle) {
    const YAML::Node list = root[key];
    if (!list) return;
    if (!list.IsSequence()) bad(path, key, "expected a list of processes");
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string at = std::string(key) + "[" + std::to_string(i) + "].";
      const YAML::Node p = list[i];
      if (!p.IsMap()) bad(path, at, "expected a map");
      onlyKeys(p, path, at, {"name", "exe", "config", "set", "args", "ends_mission", "restart", "role"});
      ProcessSpec s;
      s.per_vehicle = per_vehicle;
      if (!p["name"] || !p["exe"]) bad(path, at + "name", "every process needs a name and an exe");
      s.name = scalar<std::string>(p["name"], path, at + "name", "a string");
      s.exe = scalar<std::string>(p["exe"], path, at + "exe", "a string");
      if (p["config"]) s.config = scalar<std::string>(p["config"], path, at + "config", "a path");
      s.set = strings(p["set"], path, at + "set");
      s.args = strings(p["args"], path, at + "args");
      if (p["ends_mission"])
        s.ends_mission = scalar<bool>(p["ends_mission"], path, at + "ends_mission", "true or false");
      if (p["restart"]) s.restart = scalar<bool>(p["restart"], path, at + "restart", "true or false");
      if (p["role"]) {
        s.role = scalar<std::string>(p["role"], path, at + "role", "merger, reader or replica");
        if (per_vehicle) bad(path, at + "role", "a per-vehicle process has its vehicle's role");
        if (s.role != "merger" && s.role != "reader" && s.role != "replica")
          bad(path, at + "role", "expected merger, reader or replica");
      }
      m.processes.push_back(s);
    }
  };
  procs("site", false);
  procs("per_vehicle", true);
  if (m.processes.empty()) throw std::runtime_error(path + ": no processes (site: / per_vehicle:)");
  validate(m);
  return m;
}
}  // namespace

void validate(const Mission& m) {
  const std::string& f = m.file;
  std::set<int> ids;
  for (int v : m.vehicles)
    if (!ids.insert(v).second) bad(f, "vehicles", "vehicle " + std::to_string(v) + " is listed twice");
  std::set<std::string> names;
  for (const auto& p : m.processes) {
    if (p.name.empty() || p.name.find_first_of(" ./") != std::string::npos)
      bad(f, "name", "process name '" + p.name + "' must be a non-empty word (no spaces, dots or slashes)");
    if (!names.insert(p.name).second) bad(f, "name", "process name '" + p.name + "' is used twice");
    if (p.exe.empty()) bad(f, p.name + ".exe", "empty");
  }
  if (m.domain < -1 || m.domain > 230) bad(f, "domain", "expected 0..230");
  if (m.pki_days < 1 || m.pki_days > 3650) bad(f, "security.days", "expected 1..3650");
  if (m.max_restarts < 0 || m.max_restarts > 1000) bad(f, "restart.max_restarts", "expected 0..1000");
  if (!(m.backoff_s >= 0) || !(m.backoff_max_s >= m.backoff_s))
    bad(f, "restart.backoff_s", "expected 0 <= backoff_s <= backoff_max_s");
  if (!(m.stop_timeout_s > 0) || m.stop_timeout_s > 3600) bad(f, "stop_timeout_s", "expected a number in (0, 3600]");
  if (!(m.drain_s >= 0) || m.drain_s > 3600) bad(f, "drain_s", "expected a number in [0, 3600]");
  if (!(m.max_duration_s >= 0)) bad(f, "max_duration_s", "expected a number >= 0");
  if (!(m.speed >= 1 && m.speed <= 100))
    bad(f, "speed", "expected a number in [1, 100] (mission seconds per real second)");
}

std::string substitute(std::string s, int vehicle, const std::string& out) {
  auto rep = [&](const std::string& from, const std::string& to) {
    for (size_t p = s.find(from); p != std::string::npos; p = s.find(from, p + to.size()))
      s.replace(p, from.size(), to);
  };
  rep("{vehicle}", std::to_string(vehicle));
  rep("{out}", out);
  return s;
}

std::vector<PlannedProcess> plan(const Mission& m, const std::string& bin_dir, const std::string& out_abs,
                                 const std::function<bool(const std::string&)>& exists) {
  std::vector<PlannedProcess> out;
  for (size_t i = 0; i < m.processes.size(); ++i) {
    const auto& s = m.processes[i];
    const std::vector<int> ids = s.per_vehicle ? m.vehicles : std::vector<int>{0};
    for (int v : ids) {
      PlannedProcess p;
      p.spec = i;
      p.vehicle = v;
      p.label = s.name + (v > 0 ? "." + std::to_string(v) : "");
      std::string exe = s.exe;
      if (exe.find('/') == std::string::npos && exists((std::filesystem::path(bin_dir) / exe).string()))
        exe = (std::filesystem::path(bin_dir) / exe).string();
      p.argv.push_back(exe);
      if (!s.config.empty()) {
        p.argv.push_back("--config");
        p.argv.push_back(substitute(s.config, v, out_abs));
      }
      if (v > 0) {
        p.argv.push_back("--vehicle-id");
        p.argv.push_back(std::to_string(v));
      }
      for (const auto& kv : s.set) {
        p.argv.push_back("--set");
        p.argv.push_back(substitute(kv, v, out_abs));
      }
      for (const auto& a : s.args) p.argv.push_back(substitute(a, v, out_abs));
      out.push_back(std::move(p));
    }
  }
  return out;
}

ExitDecision decideExit(int status, bool stopping, double uptime_s, int restarts, const Mission& m,
                        const ProcessSpec& spec, double backoff_s) {
  ExitDecision d;
  const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  d.how = WIFEXITED(status)
              ? "exited with status " + std::to_string(WEXITSTATUS(status))
              : "killed by signal " + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  if (stopping) {
    d.kind = ExitDecision::Kind::kStopped;
  } else if (clean) {
    d.kind = ExitDecision::Kind::kFinished;
  } else if (WIFEXITED(status) && (WEXITSTATUS(status) == 127 || WEXITSTATUS(status) == 2) && uptime_s < 5) {
    d.kind = ExitDecision::Kind::kCannotStart;
    d.why = WEXITSTATUS(status) == 2 ? "bad command line or configuration, see its log" : "not executable";
  } else if (!spec.restart || restarts >= m.max_restarts) {
    d.kind = ExitDecision::Kind::kGiveUp;
  } else {
    d.kind = ExitDecision::Kind::kRestart;
    d.delay_s = backoff_s;
    d.next_backoff_s = std::min(backoff_s * 2, m.backoff_max_s);
  }
  return d;
}

std::string identityRole(const Mission& m, const PlannedProcess& p) {
  const ProcessSpec& s = m.processes.at(p.spec);
  if (p.vehicle > 0) return "vehicle:" + std::to_string(p.vehicle);
  if (!s.role.empty()) return s.role;
  // a site entry that runs as one vehicle's process (e.g. its planner: --vehicle-id N)
  for (size_t i = 0; i + 1 < s.args.size(); ++i)
    if (s.args[i] == "--vehicle-id") {
      const std::string& n = s.args[i + 1];
      // as the process parses it ("02" is vehicle 2, whose partition is vehicle/2)
      if (!n.empty() && n.size() < 10 && n.find_first_not_of("0123456789") == std::string::npos) {
        const long id = std::stol(n);
        if (id > 0) return "vehicle:" + std::to_string(id);
      }
    }
  const std::string base = std::filesystem::path(s.exe).filename().string();
  if (base == "helimap-map-merger") return "merger";
  if (base == "helimap-map-replica") return "replica";  // it may serve queries of its copy
  return "reader";
}

}  // namespace helimap::launch

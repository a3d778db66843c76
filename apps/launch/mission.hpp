// helimap-launch's mission plan: the mission file parsed and validated, and
// the processes it starts with their command lines (pure: no fork, no I/O but
// reading the file). The supervisor (supervisor.cpp) carries the plan out;
// log_mux.hpp prefixes the processes' output; summary.hpp writes
// summary.json. Unit-tested in tests/unit/test_launch.cpp.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace helimap::launch {

struct ProcessSpec {
  std::string name;               // e.g. "nav_source"
  std::string exe;                // resolved against the launcher's directory
  std::string config;             // --config (optional)
  std::vector<std::string> set;   // --set KEY=VALUE ({vehicle} and {out} substituted)
  std::vector<std::string> args;  // extra arguments ({vehicle} and {out} substituted)
  bool per_vehicle = true;
  bool ends_mission = false;  // the mission ends when all of these exited 0
  bool restart = true;
  // the DDS Security role of its identity (docs/security.md): "merger" or
  // "reader" for a site process; "" : vehicle:N per vehicle or for a site
  // process given --vehicle-id N, "merger" for helimap-map-merger, "replica"
  // for helimap-map-replica, "reader" for any other site process
  std::string role;
};

struct Mission {
  std::string name;
  std::string file;
  std::vector<int> vehicles;
  std::vector<ProcessSpec> processes;  // start order: site first, then per vehicle
  int domain = -1;                     // -1: $HELIMAP_DOMAIN or 0
  std::string dds_uri;                 // CYCLONEDDS_URI when not set in the environment
  int max_restarts = 3;
  double backoff_s = 0.5, backoff_max_s = 5.0;
  double stop_timeout_s = 15.0;
  double drain_s = 3.0;       // after the ending processes exit, before stopping the rest
  double max_duration_s = 0;  // 0: no limit (real seconds, as drain_s and stop_timeout_s)
  // simulated time (runtime/mission_clock.hpp): mission seconds per real second, handed to every
  // process as HELIMAP_MISSION_SPEED; 1: real time. Bounded [1, 100].
  double speed = 1.0;
  // --step S: a stepped mission: the clock stands at 0 and advances S mission seconds per SIGUSR1
  // to the launcher; SIGUSR2 lets it run free (0: not stepped)
  double step_s = 0;
  std::string out_dir = "out";
  // DDS Security (docs/security.md): on unless the mission says `security:
  // {enabled: false}` (the launcher then warns). The PKI is made in pki_dir
  // ("" : <out>/pki) by helimap-pki when it is missing; identities last pki_days.
  bool security = true;
  std::string pki_dir;
  int pki_days = 30;
};

// Parses and validates a mission YAML; throws std::runtime_error naming the
// file, the key and what was expected.
Mission loadMission(const std::string& path);
// The checks loadMission makes (unique vehicles and names, ranges).
void validate(const Mission& m);

// "{vehicle}" and "{out}" replaced.
std::string substitute(std::string s, int vehicle, const std::string& out);

struct PlannedProcess {
  size_t spec;        // index into Mission::processes
  int vehicle;        // 0 for a site process
  std::string label;  // "name" or "name.vehicle"
  std::vector<std::string> argv;
};
// Every process of the mission in start order with its command line. An exe
// without a slash is taken from bin_dir when exists() says it is there.
std::vector<PlannedProcess> plan(const Mission& m, const std::string& bin_dir, const std::string& out_abs,
                                 const std::function<bool(const std::string&)>& exists);

// The security role of a planned process: "vehicle:N", "merger" or "reader".
std::string identityRole(const Mission& m, const PlannedProcess& p);

// What to do when a process exited with wait status `status`.
struct ExitDecision {
  enum class Kind { kFinished, kStopped, kCannotStart, kGiveUp, kRestart } kind;
  std::string how;  // "exited with status 1" / "killed by signal 9 (Killed)"
  std::string why;  // for kCannotStart
  double delay_s = 0, next_backoff_s = 0;
};
ExitDecision decideExit(int status, bool stopping, double uptime_s, int restarts, const Mission& m,
                        const ProcessSpec& spec, double backoff_s);

// Runs it (supervisor.cpp); returns the launcher's exit code.
int run(const Mission& m, const std::string& bin_dir);

}  // namespace helimap::launch

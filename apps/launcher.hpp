// helimap-launch: starts the processes of a deployment (ROS 2 launch in
// spirit): N vehicles x the per-vehicle components, plus the site components,
// with their configs and vehicle ids; prefixes and aggregates their logs;
// forwards signals; restarts a crashed process with backoff up to a limit;
// stops everything cleanly when the mission ends; exits non-zero with a clear
// message when a process cannot start or keeps crashing.
#pragma once

#include <string>
#include <vector>

namespace helimap::launch {

struct ProcessSpec {
  std::string name;               // e.g. "nav_source"
  std::string exe;                // resolved against the launcher's directory
  std::string config;             // --config (optional)
  std::vector<std::string> set;   // --set KEY=VALUE ({vehicle} and {out} substituted)
  std::vector<std::string> args;  // extra arguments
  bool per_vehicle = true;
  bool ends_mission = false;      // the mission ends when all of these exited 0
  bool restart = true;
};

struct Mission {
  std::string name;
  std::string file;
  std::vector<int> vehicles;
  std::vector<ProcessSpec> processes;  // start order
  int domain = -1;                     // -1: $HELIMAP_DOMAIN or 0
  std::string dds_uri;                 // CYCLONEDDS_URI when not set in the environment
  int max_restarts = 3;
  double backoff_s = 0.5, backoff_max_s = 5.0;
  double stop_timeout_s = 15.0;
  double drain_s = 3.0;                // after the ending processes exit, before stopping the rest
  double max_duration_s = 0;           // 0: no limit
  std::string out_dir = "out";
  bool post_process = true;            // exports and summary into out/
  std::string picture_world;           // outlines on the pictures
  std::string picture_flights;         // flight plans drawn on the pictures ({vehicle} substituted)
};

// Parses a mission YAML; throws std::runtime_error naming the file and key.
Mission loadMission(const std::string& path);

// Runs it; returns the launcher's exit code.
int run(const Mission& m, const std::string& bin_dir);

}  // namespace helimap::launch

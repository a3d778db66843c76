// helimap-launch MISSION.yaml [--out DIR] [--max-duration S] [--speed X] [--step S]
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>

#include "mission.hpp"

int main(int argc, char** argv) {
  std::string mission_file, out;
  double max_duration = -1, speed = -1, step = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << "usage: helimap-launch MISSION.yaml [--out DIR] [--max-duration S] [--speed X] [--step S]\n\n"
                   "Starts every process of a mission (site components, then N vehicles x the\n"
                   "per-vehicle components) with their configs and vehicle ids, prefixes their\n"
                   "logs with [name.vehicle], forwards SIGINT/SIGTERM, restarts a crashed process\n"
                   "with exponential backoff up to restart.max_restarts, and stops everything in\n"
                   "reverse order when the processes marked ends_mission have finished.\n"
                   "Writes DIR/summary.json (CPU, memory, restarts and end of every process);\n"
                   "exports and pictures are made afterwards by `helimap-mapctl report DIR`.\n\n"
                   "  --out DIR           output directory (default: the mission's out_dir)\n"
                   "  --max-duration S    stop after S seconds (exit 4)\n"
                   "  --speed X           simulated time: the mission clock runs X times as fast as\n"
                   "                      real time (1..100; default: the mission's speed, or 1).\n"
                   "                      Every process follows it; real sensors refuse it.\n"
                   "  --step S            a stepped mission: the clock stands at 0 until the launcher gets\n"
                   "                      SIGUSR1, then runs S mission seconds (at --speed) and stands\n"
                   "                      again; each SIGUSR1 one more step, SIGUSR2 runs it free to the end.\n"
                   "                      Every process stops at the same mission time (docs/conventions.md).\n"

                   "Exit: 0 done, 2 a process cannot start / bad mission file, 3 a process keeps\n"
                   "crashing, 4 max duration reached, 130 interrupted.\n";
      return 0;
    } else if (a == "--out" && i + 1 < argc) {
      out = argv[++i];
    } else if (a == "--max-duration" && i + 1 < argc) {
      max_duration = std::atof(argv[++i]);
    } else if (a == "--speed" && i + 1 < argc) {
      char* end = nullptr;
      const std::string v = argv[++i];
      speed = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(speed >= 1 && speed <= 100)) {
        std::cerr << "helimap-launch: --speed expects a number in [1, 100], got '" << v << "'\n";
        return 2;
      }
    } else if (a == "--step" && i + 1 < argc) {
      char* end = nullptr;
      const std::string v = argv[++i];
      step = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(step >= 0.001 && step <= 86400)) {
        std::cerr << "helimap-launch: --step expects mission seconds in [0.001, 86400], got '" << v << "'\n";
        return 2;
      }
    } else if (!a.empty() && a[0] != '-' && mission_file.empty()) {
      mission_file = a;
    } else {
      std::cerr << "helimap-launch: unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  if (mission_file.empty()) {
    std::cerr << "helimap-launch: a mission file is required (see --help)\n";
    return 2;
  }
  try {
    auto m = helimap::launch::loadMission(mission_file);
    if (!out.empty()) m.out_dir = out;
    if (max_duration >= 0) m.max_duration_s = max_duration;
    if (speed > 0) m.speed = speed;
    if (step > 0) m.step_s = step;
    const std::string bin = std::filesystem::canonical("/proc/self/exe").parent_path().string();
    return helimap::launch::run(m, bin);
  } catch (const std::exception& e) {
    std::cerr << "helimap-launch: error: " << e.what() << "\n";
    return 2;
  }
}

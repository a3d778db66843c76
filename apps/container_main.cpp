// helimap-container: several components in one process, on one DDS
// participant and one executor (ROS 2's component container in spirit).
#include "helimap/config/schema.hpp"
#include "helimap/global_mapper/global_mapper.hpp"
#include "helimap/ground_station/ground_station.hpp"
#include "helimap/local_mapper/local_mapper.hpp"
#include "helimap/map_merger/map_merger.hpp"
#include "helimap/map_replica/map_replica.hpp"
#include "helimap/nav_source/nav_source.hpp"
#include "helimap/planner/planner.hpp"
#include "helimap/position_fix/position_fix.hpp"
#include "helimap/scanner_driver/scanner_driver.hpp"

#include <cstdlib>
#include <iostream>
#include <map>
#include <sstream>

using namespace helimap;

namespace {

std::vector<runtime::ComponentSpec> registry() {
  return {scanner_driver::spec(), nav_source::spec(),  local_mapper::spec(),   global_mapper::spec(),
          map_merger::spec(),     map_replica::spec(), ground_station::spec(), position_fix::spec()};
}

void usage(std::ostream& o) {
  o << "usage: helimap-container --components NAME[,NAME...] [--vehicle-id N] [--domain N]\n"
       "                         [--config NAME=FILE]... [--config-section NAME=KEY]... [--set NAME.KEY=VALUE]...\n"
       "                         [--log-level debug|info|warn|error] [--clock own|topic] [--list]\n\n"
       "Runs the named components in this one process, on one DDS participant and one\n"
       "executor: constructed and configured in the order given, activated, and at SIGINT/\n"
       "SIGTERM deactivated and shut down in reverse order (so a producer flushes into its\n"
       "consumer before the consumer stops). Each component keeps its own options, its\n"
       "own log prefix and its own Diagnostics, exactly as when it runs as a process.\n\n"
       "  --components A,B    the components, e.g. local_mapper,global_mapper\n"
       "  --config A=FILE     options of component A (YAML; unknown keys and bad values stop startup)\n"
       "  --config-section A=K   use the map under top-level key K of A's file\n"
       "  --set A.KEY=VALUE   override one option of A, e.g. --set local_mapper.update_rate=2\n"
       "  --vehicle-id N      the vehicle every per-vehicle component serves\n"
       "  --clock topic       take the mission clock from helimap-launch's helimap/clock (started by hand into a\n"
       "                      running mission; see docs/conventions.md)\n"
       "  --list              the components this container can host\n"
       "DDS: set CYCLONEDDS_URI. Exit: 0 clean, 1 runtime failure, 2 bad command line or config.\n";
}

[[noreturn]] void fail(const std::string& m) {
  std::cerr << "helimap-container: " << m << " (see --help)\n";
  std::exit(2);
}

std::pair<std::string, std::string> split(const std::string& s, char sep, const char* flag) {
  const auto p = s.find(sep);
  if (p == std::string::npos || p == 0 || p + 1 == s.size())
    fail(std::string(flag) + " expects NAME" + sep + "VALUE, got '" + s + "'");
  return {s.substr(0, p), s.substr(p + 1)};
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> names;
  std::map<std::string, std::string> configs, sections;
  std::map<std::string, std::vector<std::string>> sets;
  long vehicle = -1;
  runtime::HostOptions ho;
  ho.domain = runtime::envDomain();
  if (const char* c = std::getenv("HELIMAP_MISSION_CLOCK")) ho.clock_from_topic = std::string(c) == "topic";
  auto need = [&](int& i, const char* flag) -> std::string {
    if (i + 1 >= argc) fail(std::string(flag) + " needs a value");
    return argv[++i];
  };
  const auto all = registry();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      usage(std::cout);
      return 0;
    } else if (a == "--list") {
      for (const auto& s : all) std::cout << s.name << "  " << s.summary << "\n";
      return 0;
    } else if (a == "--components") {
      std::stringstream ss(need(i, "--components"));
      for (std::string n; std::getline(ss, n, ',');) names.push_back(n);
    } else if (a == "--config") {
      configs.insert(split(need(i, "--config"), '=', "--config"));
    } else if (a == "--config-section") {
      sections.insert(split(need(i, "--config-section"), '=', "--config-section"));
    } else if (a == "--set") {
      const auto [n, kv] = split(need(i, "--set"), '.', "--set");
      sets[n].push_back(kv);
    } else if (a == "--vehicle-id") {
      const std::string v = need(i, "--vehicle-id");
      char* end = nullptr;
      vehicle = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || vehicle < 0 || vehicle > 1000000)
        fail("--vehicle-id expects an integer in [0, 1000000]");
    } else if (a == "--domain") {
      const std::string v = need(i, "--domain");
      char* end = nullptr;
      ho.domain = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || ho.domain < 0 || ho.domain > 230)
        fail("--domain expects an integer in [0, 230]");
    } else if (a == "--log-level") {
      const std::string l = need(i, "--log-level");
      if (!runtime::parseLogLevel(l, ho.level)) fail("--log-level expects debug|info|warn|error, got '" + l + "'");
    } else if (a == "--clock") {
      const std::string c = need(i, "--clock");
      if (c != "own" && c != "topic") fail("--clock expects own or topic, got '" + c + "'");
      ho.clock_from_topic = c == "topic";
    } else {
      fail("unknown argument '" + a + "'");
    }
  }
  if (names.empty()) fail("--components is required");
  std::vector<runtime::ComponentSpec> specs;
  for (const auto& n : names) {
    auto it = std::find_if(all.begin(), all.end(), [&](const runtime::ComponentSpec& s) { return s.name == n; });
    if (it == all.end()) fail("unknown component '" + n + "' (see --list)");
    if (std::any_of(specs.begin(), specs.end(), [&](const runtime::ComponentSpec& s) { return s.name == n; }))
      fail("component '" + n + "' given twice");
    if (it->needs_vehicle_id && vehicle < 1) fail(n + " needs --vehicle-id N (N >= 1)");
    specs.push_back(*it);
  }
  for (const auto& m : {configs, sections})
    for (const auto& [n, v] : m)
      if (std::none_of(names.begin(), names.end(), [&](const std::string& x) { return x == n; }))
        fail("--config for '" + n + "', which is not in --components");
  for (const auto& [n, v] : sets)
    if (std::none_of(names.begin(), names.end(), [&](const std::string& x) { return x == n; }))
      fail("--set for '" + n + "', which is not in --components");
  for (auto& s : specs) {
    try {
      std::vector<std::string> warnings;
      config::loadFileWithOverrides(configs.count(s.name) ? configs[s.name] : "", sets[s.name], s.describe, &warnings,
                                    sections.count(s.name) ? sections[s.name] : "");
      for (const auto& w : warnings) std::cerr << "warn " << s.name << ": " << w << "\n";
    } catch (const config::ConfigError& e) {
      std::cerr << "error " << s.name << ": bad configuration: " << e.what() << "\n";
      return 2;
    }
  }
  ho.vehicle_id = static_cast<uint32_t>(vehicle < 0 ? 0 : vehicle);
  return runtime::runHosted(specs, ho);
}

// The world and flight-plan YAML files: refused with ConfigError or loaded;
// a flight that loads is simulated (bounded: the plan's limits keep it small).
#include "fuzz_file.hpp"
#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"

using namespace helimap;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string p = fuzzFile(data, size, ".yaml");
  try {
    (void)config::loadWorld(p);
  } catch (const config::ConfigError&) {
  }
  try {
    const auto f = config::loadFlightPlan(p);
    (void)core::simulateFlight(f.plan, 10.0, 60.0);
  } catch (const config::ConfigError&) {
  }
  return 0;
}

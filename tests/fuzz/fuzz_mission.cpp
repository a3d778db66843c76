// The launcher's mission YAML: refused with an error naming the file, or a
// mission plan.
#include "fuzz_file.hpp"
#include "mission.hpp"

#include <stdexcept>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string p = fuzzFile(data, size, ".yaml");
  try {
    (void)helimap::launch::loadMission(p);
  } catch (const std::runtime_error&) {
  }
  return 0;
}

// The laser calibration YAML: any bytes are refused with ConfigError naming
// the file, or give a calibration that validates.
#include "fuzz_file.hpp"
#include "helimap/config/core_options.hpp"

using namespace helimap;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string p = fuzzFile(data, size, ".yaml");
  try {
    const auto c = config::loadCalibration(p);
    c.validate();
  } catch (const config::ConfigError&) {
  }
  return 0;
}

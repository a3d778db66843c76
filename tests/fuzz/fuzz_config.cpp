// Component options through the schema, as every process loads them
// (sections of the core's option structs, and --set overrides from the
// input's first line): refused with ConfigError or loaded within range.
#include "helimap/config/core_options.hpp"

using namespace helimap;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  core::LocalMapOptions lm;
  core::KdTreeOptions kd;
  core::SensorLimits sl;
  core::ScanFilterOptions sf;
  core::NavNoise nn;
  auto d = [&](config::Schema& s) {
    s.section("local_map", [&](config::Schema& x) { config::describe(x, lm); });
    s.section("tree", [&](config::Schema& x) { config::describe(x, kd); });
    s.section("sensor", [&](config::Schema& x) { config::describe(x, sl); });
    s.section("filter", [&](config::Schema& x) { config::describe(x, sf); });
    s.section("noise", [&](config::Schema& x) { config::describe(x, nn); });
  };
  try {
    config::loadString(text, "fuzz.yaml", d);
  } catch (const config::ConfigError&) {
  }
  const auto nl = text.find('\n');
  try {
    config::loadFileWithOverrides("", {text.substr(0, nl)}, d);
  } catch (const config::ConfigError&) {
  }
  return 0;
}

// YAML as the config loaders read it: what yaml-cpp accepts but a config
// must not hold is refused with a ConfigError naming the file and the key
// (docs/formats.md, "YAML files"). For the loaders that walk YAML themselves
// (calibration, world, flight plan, mission); the Schema uses it too.
#pragma once

#include "helimap/config/schema.hpp"

#include <yaml-cpp/yaml.h>

#include <string>

namespace helimap::config {

// Parses text (name in messages) and checks the whole tree: every key of
// every map is a plain scalar, no key appears twice in one map, nesting at
// most 64 levels. Throws ConfigError.
YAML::Node parseYaml(const std::string& text, const std::string& name);
// readConfigText + parseYaml.
YAML::Node loadYamlFile(const std::string& path);

}  // namespace helimap::config

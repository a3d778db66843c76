// The thesis' scene (config/flights/thesis-example.yaml over the urban block
// with the thesis' scanner) and its mission in thesis mode, configured from
// config/thesis.yaml through the components' own option descriptions: what
// helimap-thesis runs and the thesis tests check (docs/thesis-reproduction.md).
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/global_mapper/global_mapper.hpp"
#include "helimap/local_mapper/local_mapper.hpp"
#include "helimap/replay/thesis.hpp"

#include <string>
#include <vector>

namespace helimap::thesis {

// src: the helimap source tree (config/). Throws config::ConfigError naming a bad file.
inline replay::ThesisScene thesisScene(const std::string& src) {
  replay::ThesisScene s;
  s.world = config::loadWorld(src + "/config/worlds/urban.yaml");
  s.flight = config::loadFlightPlan(src + "/config/flights/thesis-example.yaml").plan;
  s.laser.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  s.laser.max_range_m = s.laser.cal.max_range_m;
  return s;
}

// The mission of the local and global mapper options in `file` (a section each when `sections`,
// as config/thesis.yaml has them; else the file is one component's), with overrides "key=value".
inline replay::SimulatedMission missionFrom(const std::string& local_file, const std::string& global_file,
                                            bool sections, const replay::ThesisScene& sc,
                                            const std::vector<std::string>& local_over = {},
                                            const std::vector<std::string>& global_over = {}, size_t batch = 25) {
  local_mapper::Options lo;
  config::loadFileWithOverrides(
      local_file, local_over, [&](config::Schema& s) { local_mapper::describe(s, lo); }, nullptr,
      sections ? "local_mapper" : "");
  global_mapper::Options go;
  config::loadFileWithOverrides(
      global_file, global_over, [&](config::Schema& s) { global_mapper::describe(s, go); }, nullptr,
      sections ? "global_mapper" : "");
  replay::SimulatedMission m;
  m.local = local_mapper::stageOptions(lo);
  m.global = global_mapper::stageOptions(go);
  m.laser = sc.laser;
  m.batch = batch;
  return m;
}

// Thesis mode: config/thesis.yaml's sections, 500 Hz in updates of 25 samples (§6.2.1: the local map
// updated at 20 Hz).
inline replay::SimulatedMission thesisMission(const std::string& src, const replay::ThesisScene& sc,
                                              const std::vector<std::string>& local_over = {},
                                              const std::vector<std::string>& global_over = {}) {
  return missionFrom(src + "/config/thesis.yaml", src + "/config/thesis.yaml", true, sc, local_over, global_over);
}

}  // namespace helimap::thesis

// The thesis' scene (config/flights/thesis-example.yaml over the urban block
// with the thesis' scanner) and its mission in thesis mode, configured from
// config/thesis.yaml through the components' own option descriptions: shared by
// the thesis figure tests and the thesis mission test.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/global_mapper/global_mapper.hpp"
#include "helimap/local_mapper/local_mapper.hpp"
#include "helimap/replay/thesis.hpp"

#include <string>
#include <vector>

namespace helimap::test {

inline replay::ThesisScene thesisScene(const std::string& src) {
  replay::ThesisScene s;
  s.world = config::loadWorld(src + "/config/worlds/urban.yaml");
  s.flight = config::loadFlightPlan(src + "/config/flights/thesis-example.yaml").plan;
  s.laser.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  s.laser.max_range_m = s.laser.cal.max_range_m;
  return s;
}

inline replay::SimulatedMission thesisMission(const std::string& src, const replay::ThesisScene& sc,
                                              const std::vector<std::string>& local_over = {},
                                              const std::vector<std::string>& global_over = {}) {
  local_mapper::Options lo;
  config::loadFileWithOverrides(
      src + "/config/thesis.yaml", local_over, [&](config::Schema& s) { local_mapper::describe(s, lo); }, nullptr,
      "local_mapper");
  global_mapper::Options go;
  config::loadFileWithOverrides(
      src + "/config/thesis.yaml", global_over, [&](config::Schema& s) { global_mapper::describe(s, go); }, nullptr,
      "global_mapper");
  replay::SimulatedMission m;
  m.local = local_mapper::stageOptions(lo);
  m.global = global_mapper::stageOptions(go);
  m.laser = sc.laser;
  m.batch = 25;  // 500 Hz in updates of 25 samples (§6.2.1: the local map updated at 20 Hz)
  return m;
}

}  // namespace helimap::test

// Simulated recordings: a flight flown through the world with the thesis'
// rangefinder, written as the nav log CSV (docs/formats.md, the nav estimate)
// and the laser capture (PIC ASCII lines or binary frames, §4.1/§4.2).
#pragma once

#include "helimap/core/flight.hpp"
#include "helimap/core/rangefinder.hpp"

#include <string>
#include <vector>

namespace helimap::replay {

struct Capture {
  std::string nav_csv;
  std::string laser;                     // bytes
  std::vector<core::NavSample> truth;    // true body poses at nav_rate_hz
  std::vector<core::SimSample> samples;  // what the laser measured, with the truth
};

Capture simulateCapture(const core::FlightPlan& plan, const core::NavNoise& noise, const core::World& world,
                        const core::RangefinderModel& model, bool binary, double nav_rate_hz = 100.0,
                        bool blocks = false);  // binary: 8-sample block frames instead of one frame per sample

}  // namespace helimap::replay

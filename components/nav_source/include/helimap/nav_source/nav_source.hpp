// nav_source: publishes the vehicle's NavState from a simulated flight (with
// the estimate's noise and GPS-dropout drift) or from a recorded nav log
// (docs/formats.md), paced on the mission clock or as fast as possible.
// Non-finite or discontinuous poses are rejected (counted) and never published.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/core/nav_log.hpp"
#include "helimap/core/position_fix.hpp"
#include "helimap/runtime/component.hpp"

#include <string>
#include <vector>

namespace helimap::nav_source {

struct Options {
  enum class Source { kSim, kLog };
  Source source = Source::kSim;
  std::string flight_plan;      // source: sim
  std::string nav_log;          // source: log (nav.csv)
  double log_t0_s = 0.0;        // mission time of t = 0 in the log
  double rate_hz = 100.0;       // sim: publish rate
  bool paced = true;            // false: as fast as possible
  double start_delay_s = 0.0;   // flight t=0 at this mission time (sim)
  double max_jump_m = 5.0;      // a position step larger than this between samples is a discontinuity
  double max_speed_mps = 60.0;  // ... or faster than this
  double linger_s = 1.0;        // after the last pose: stay alive (late joiners), then exit
  bool exit_at_end = true;
  bool follow_route = false;  // sim: fly the vehicle's Route (helimap/route) from its start time on
  // Position fixes from the map (helimap/position_fix, docs/position-fix.md): fused into the estimate
  // while it is DEGRADED; the correction travels in NavState.fix_correction_ned_m.
  bool fuse_fixes = false;
  core::FixFusionOptions fusion;
};

void describe(config::Schema& s, Options& o);

using core::NavLog;
using core::parseNavLog;

class NavSource : public runtime::Component {
 public:
  NavSource(runtime::Context ctx, Options o);
  void configure(dds::Executor& exec) override;
  void activate() override;

 private:
  void tick();
  void scheduleNext();  // paced: the clock wakes at the next pose's stamp, not on a short poll
  Options opt_;
  dds::Executor* exec_ = nullptr;
  size_t timer_ = 0;
  std::vector<core::NavSample> samples_;  // the estimate to publish, in time order
  size_t next_ = 0;
  bool have_last_ = false;
  core::NavSample last_{};
  int64_t end_seen_ns_ = -1;
  std::unique_ptr<dds::Publication<helimap_msg_NavState>> writer_;
  // follow_route: the true trajectory and the plan it came from, and the route reader
  std::vector<core::NavSample> truth_;
  core::FlightPlan plan_;
  core::NavNoise noise_;
  uint64_t route_seq_ = 0;
  void onRoute();
  std::unique_ptr<dds::Subscription<helimap_msg_Route>> route_reader_;
  // fuse_fixes
  void onFix();
  std::unique_ptr<dds::Subscription<helimap_msg_PositionFix>> fix_reader_;
  std::unique_ptr<core::FixFusion> fusion_;
};

// The component's description for a process main or helimap-container: its
// own Options, their schema, and a factory.
runtime::ComponentSpec spec();

}  // namespace helimap::nav_source

// planner (one per vehicle): flies its vehicle to a goal on the live shared
// map. It keeps a replica of the shared map on board (live::ReplicaClient),
// publishes the direct route when the map shows nothing on it, checks the
// route ahead against the map every replan_period_s, and replans around
// whatever the map shows (A* on the replica, keeping clearance_m) — before
// the vehicle's own laser can see it when another vehicle mapped it first.
// The simulated flight follows the Route (nav_source and scanner_driver with
// follow_route).
#pragma once

#include "helimap/live/live.hpp"
#include "helimap/runtime/component.hpp"

#include <array>
#include <optional>

namespace helimap::planner {

struct Options {
  std::array<double, 3> goal_ned_m{0, 0, -9};
  double depart_after_s = 5.0;  // first route this long after the first pose (the shared map fills meanwhile)
  double speed_mps = 4.0;
  double clearance_m = 3.0;  // kept from every occupied cell of the shared map
  double replan_period_s = 0.5;
  double route_delay_s = 0.5;  // a route is flown from this long after it is published
  double hover_s = 3.0;        // at the goal, then the flight ends
  double plan_resolution_m = 1.0;
  double plan_margin_m = 40.0;   // the search box around start and goal (horizontally)
  double plan_vertical_m = 0.5;  // ... and vertically: plan at the flight's altitude (a laser maps walls in a band)
  bool unknown_is_free = true;   // plan through unknown space (the laser clears it as the vehicle flies)
  double obstacle_band_m = 4.0;  // an obstacle this far above or below the flight's altitude blocks its column
};

void describe(config::Schema& s, Options& o);

class Planner : public runtime::Component {
 public:
  Planner(runtime::Context ctx, Options o);
  void configure(dds::Executor& exec) override;

 private:
  void onNav();
  void tick();
  bool blocked(const std::vector<core::Vec3>& route, core::Vec3* where) const;
  void publish(const std::vector<core::Vec3>& route, uint8_t reason);

  Options opt_;
  std::unique_ptr<live::ReplicaClient> replica_;
  std::unique_ptr<dds::Subscription<helimap_msg_NavState>> nav_reader_;
  std::unique_ptr<dds::Publication<helimap_msg_Route>> route_writer_;
  std::optional<core::Vec3> position_;
  int64_t first_pose_ns_ = -1;
  std::vector<core::Vec3> route_;  // current route, start first
  uint64_t seq_ = 0;
  bool arrived_ = false;
};

runtime::ComponentSpec spec();

}  // namespace helimap::planner

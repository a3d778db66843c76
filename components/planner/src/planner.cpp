#include "helimap/planner/planner.hpp"

#include "helimap/config/schema.hpp"
#include "helimap/core/planner.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <cmath>
#include <sstream>

namespace helimap::planner {

void describe(config::Schema& s, Options& o) {
  s.field("goal_ned_m", o.goal_ned_m, "where to fly (NED m)", {-1e5, 1e5});
  s.field("depart_after_s", o.depart_after_s, "first route this long after the first pose", {0, 3600});
  s.field("speed_mps", o.speed_mps, "route speed", {0.1, 40});
  s.field("clearance_m", o.clearance_m, "kept from every occupied cell of the shared map", {0, 50});
  s.field("replan_period_s", o.replan_period_s, "check the route ahead this often", {0.05, 60});
  s.field("route_delay_s", o.route_delay_s, "a route is flown from this long after it is published", {0, 10});
  s.field("hover_s", o.hover_s, "hover at the goal this long, then the flight ends", {0, 3600});
  s.field("plan_resolution_m", o.plan_resolution_m, "A* grid cell", {0.1, 20});
  s.field("plan_margin_m", o.plan_margin_m, "the search box around start and goal (horizontally)", {1, 1000});
  s.field("plan_vertical_m", o.plan_vertical_m,
          "the search box's vertical margin (small: plan at the flight's altitude)", {0, 1000});
  s.field("unknown_is_free", o.unknown_is_free, "plan through unknown space");
  s.field("obstacle_band_m", o.obstacle_band_m,
          "an obstacle this far above or below the flight's altitude blocks its column", {0, 1000});
}

Planner::Planner(runtime::Context ctx, Options o) : Component(std::move(ctx)), opt_(std::move(o)) {}

void Planner::configure(dds::Executor& exec) {
  auto& p = ctx_.participant;
  replica_ = std::make_unique<live::ReplicaClient>(p, exec);
  nav_reader_ = std::make_unique<dds::Subscription<helimap_msg_NavState>>(p, dds::topics::kNavState,
                                                                          dds::profiles::nav(), dds::profiles::nav(16));
  route_writer_ = std::make_unique<dds::Publication<helimap_msg_Route>>(p, dds::topics::kRoute, dds::profiles::route());
  exec.add(*nav_reader_, {[this] { onNav(); }, nullptr, nullptr});
  exec.every(runtime::toRealSeconds(opt_.replan_period_s), [this] { tick(); });
}

void Planner::onNav() {
  nav_reader_->take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) {
    if (m.vehicle_id != ctx_.vehicle_id || m.quality == helimap_msg_NAV_QUALITY_INVALID) return;
    const core::Vec3 pos(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
    if (!pos.allFinite()) {
      health_.reject("bad_nav");
      return;
    }
    position_ = pos;
    if (first_pose_ns_ < 0) first_pose_ns_ = runtime::missionNowNs();
  });
}

// Is the route within clearance of anything occupied?
bool Planner::blocked(const std::vector<core::Vec3>& route, core::Vec3* where) const {
  if (!replica_->ready()) return false;
  const auto& t = replica_->replica().tree();
  const double step = std::max(0.25, opt_.plan_resolution_m / 2);
  // hysteresis: a route the planner made keeps clearance_m on its grid; it is
  // blocked only when something comes closer than clearance_m - one grid cell
  const double margin = std::max(0.0, opt_.clearance_m - opt_.plan_resolution_m);
  for (size_t i = 0; i + 1 < route.size(); ++i) {
    const core::Vec3 a = route[i], b = route[i + 1];
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / step)));
    for (int k = 0; k <= n; ++k) {
      const core::Vec3 p = a + (b - a) * (static_cast<double>(k) / n);
      // right next to the vehicle: its own sensor's noise, not an obstacle ahead
      if (position_ && (p - *position_).norm() < opt_.clearance_m) continue;
      if (t.clearance(p, margin)) {
        if (where) *where = p;
        return true;
      }
    }
  }
  return false;
}

void Planner::publish(const std::vector<core::Vec3>& route, uint8_t reason) {
  helimap_msg_Route r{};
  r.vehicle_id = ctx_.vehicle_id;
  r.seq = ++seq_;
  r.stamp_ns = runtime::missionNowNs();
  r.start_stamp_ns = r.stamp_ns + static_cast<int64_t>(opt_.route_delay_s * 1e9);
  r.speed_mps = opt_.speed_mps;
  r.hover_s = opt_.hover_s;
  r.reason = reason;
  r.map_version = replica_->replica().version();
  std::vector<helimap_msg_PathPoint> wp;
  for (size_t i = 1; i < route.size(); ++i) wp.push_back({{route[i].x(), route[i].y(), route[i].z()}});
  dds::borrow(r.waypoints, wp);
  runtime::writeOrDrop(ctx_, health_, *route_writer_, r, "route");  // lost: the next replan sends one
  route_ = route;
  health_.count(reason == helimap_msg_ROUTE_DIRECT ? "routes_direct" : "routes_replanned");
  std::ostringstream msg;
  msg << (reason == helimap_msg_ROUTE_DIRECT ? "direct route" : "replanned route") << " " << seq_ << " from ("
      << route.front().transpose() << "): " << wp.size() << " waypoints, map version " << r.map_version;
  ctx_.log.info(msg.str());
}

void Planner::tick() {
  if (!position_ || arrived_) return;
  const core::Vec3 goal(opt_.goal_ned_m[0], opt_.goal_ned_m[1], opt_.goal_ned_m[2]);
  if ((*position_ - goal).norm() < 1.5) {
    arrived_ = true;
    ctx_.log.info("at the goal");
    return;
  }
  const int64_t now = runtime::missionNowNs();
  if (route_.empty() && now - first_pose_ns_ < static_cast<int64_t>(opt_.depart_after_s * 1e9)) return;
  // the route ahead: from where the vehicle is now
  std::vector<core::Vec3> ahead;
  if (route_.empty()) {
    ahead = {*position_, goal};
  } else {
    size_t nearest = 0;
    double best = 1e300;
    for (size_t i = 0; i + 1 < route_.size(); ++i) {
      const core::Vec3 a = route_[i], b = route_[i + 1];
      const double u = std::clamp((*position_ - a).dot(b - a) / std::max(1e-9, (b - a).squaredNorm()), 0.0, 1.0);
      const double d = (a + u * (b - a) - *position_).norm();
      if (d < best) best = d, nearest = i;
    }
    ahead.push_back(*position_);
    ahead.insert(ahead.end(), route_.begin() + static_cast<long>(nearest) + 1, route_.end());
  }
  core::Vec3 where;
  if (!blocked(ahead, &where)) {
    if (route_.empty()) publish(ahead, helimap_msg_ROUTE_DIRECT);
    return;
  }
  std::ostringstream m;
  m << "route blocked by the shared map near (" << where.transpose() << "); vehicle at (" << position_->transpose()
    << ")";
  ctx_.log.info(m.str());
  health_.count("blocked");
  core::PlanOptions po;
  po.clearance_m = opt_.clearance_m;
  po.resolution_m = opt_.plan_resolution_m;
  po.unknown_is_free = opt_.unknown_is_free;
  po.margin_box_m = opt_.plan_margin_m;
  po.vertical_margin_m = opt_.plan_vertical_m;
  po.start_free_radius_m = opt_.clearance_m;
  po.obstacle_band_m = opt_.obstacle_band_m;
  try {
    const auto plan = core::planPath(replica_->replica().tree(), *position_, goal, po);
    if (!plan) {
      ctx_.log.throttled(runtime::LogLevel::kWarn, "nopath", "no path to the goal with the clearance asked; holding");
      health_.count("no_path");
      return;
    }
    publish(plan->waypoints, helimap_msg_ROUTE_REPLANNED);
  } catch (const std::exception& e) {
    ctx_.log.throttled(runtime::LogLevel::kWarn, "plan", std::string("planning failed: ") + e.what());
    health_.count("plan_errors");
  }
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<Planner, Options>(
      "planner", "helimap-planner",
      "Flies its vehicle to a goal on the live shared map: direct route, replanned around what the map shows.", true,
      &describe);
}

}  // namespace helimap::planner

#include "helimap/core/flight.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/core/world.hpp"

#include <catch2/catch.hpp>

using namespace helimap::core;

TEST_CASE("world ray casting hits rotated buildings and the ground exactly", "[unit][sim]") {
  World w;
  w.buildings.push_back({"b", 20, 0, 10, 10, 15, M_PI / 4});
  // towards the building's centre: the near corner of a 45° rotated square is at 20 - 5*sqrt(2)
  const auto d = w.raycast(Vec3(0, 0, -5), Vec3(1, 0, 0), 100);
  REQUIRE(d);
  CHECK(*d == Approx(20 - 5 * std::sqrt(2.0)));
  const auto g = w.raycast(Vec3(0, 0, -5), Vec3(0, 0, 1), 100);
  REQUIRE(g);
  CHECK(*g == Approx(5.0));
  CHECK_FALSE(w.raycast(Vec3(0, 0, -20), Vec3(1, 0, 0), 100));  // above the roof
  CHECK(w.solid(Vec3(20, 0, -1)));
  CHECK_FALSE(w.solid(Vec3(20, 0, -16)));
  CHECK(w.touches({Vec3(13, -1, -6), Vec3(14, 0, -5)}));
  CHECK_FALSE(w.touches({Vec3(10, -1, -6), Vec3(11, 0, -5)}));
}

TEST_CASE("the flight simulator flies the plan, tilts with the accelerations and lands", "[unit][sim]") {
  FlightPlan p;
  p.start = Vec3(0, 0, 0);
  FlightStep to;
  to.kind = FlightStep::Kind::kTakeoff;
  to.target = Vec3(0, 0, -10);
  to.speed_mps = 2;
  FlightStep wp;
  wp.kind = FlightStep::Kind::kWaypoint;
  wp.target = Vec3(40, 0, -10);
  wp.speed_mps = 8;
  FlightStep h;
  h.kind = FlightStep::Kind::kHover;
  h.duration_s = 2;
  FlightStep l;
  l.kind = FlightStep::Kind::kLand;
  l.speed_mps = 1.5;
  p.steps = {to, wp, h, l};
  const auto t = simulateFlight(p, 100);
  REQUIRE(t.size() > 100);
  CHECK(t.back().pose.position.x() == Approx(40).margin(0.5));
  CHECK(t.back().pose.position.z() == Approx(0).margin(0.1));
  double min_z = 0, max_pitch = 0;
  for (const auto& s : t) {
    min_z = std::min(min_z, s.pose.position.z());
    const Vec3 rpy = rpyFromRotation(s.pose.orientation.toRotationMatrix());
    max_pitch = std::max(max_pitch, std::abs(rpy.y()));
    CHECK(std::abs(rpy.y()) < 0.25);  // a few degrees, as the thesis saw (§8.2.1)
  }
  CHECK(min_z == Approx(-10).margin(1.0));  // climbs to the altitude (the velocity loop overshoots < 1 m)
  CHECK(max_pitch > 0.02);
  NavNoise nz;
  nz.gps_dropouts.push_back({5.0, 5.0});
  const auto est = addNavError(t, nz);
  double drift_in = 0;
  bool degraded = false;
  for (size_t i = 0; i < t.size(); ++i) {
    if (est[i].degraded) {
      degraded = true;
      drift_in = std::max(drift_in, (est[i].pose.position - t[i].pose.position).norm());
    }
  }
  CHECK(degraded);
  CHECK(drift_in > 0.2);
}

TEST_CASE("the simulated rangefinder sweeps ±80° along a triangle at 2 sweeps/s", "[unit][sim]") {
  World w;
  RangefinderModel m;
  RangefinderSim sim(m, w);
  CHECK(sim.servoAngle(0) == Approx(-80 * M_PI / 180));
  CHECK(sim.servoAngle(250) == Approx(80 * M_PI / 180));
  CHECK(sim.servoAngle(500) == Approx(-80 * M_PI / 180));
  Pose body;
  body.position = Vec3(0, 0, -5);
  const auto s = sim.sample(125, body);  // straight ahead, nothing there
  CHECK(s.no_return);
}

TEST_CASE(
    "a route spliced into a flight: the same past, no jump, the waypoints flown (also lower than the start), then it "
    "ends",
    "[unit][sim]") {
  FlightPlan p;
  p.start = Vec3(30, -75, -1);
  FlightStep t;
  t.kind = FlightStep::Kind::kTakeoff;
  t.target = Vec3(0, 0, -10);
  t.speed_mps = 2;
  p.steps.push_back(t);
  FlightStep h;
  h.kind = FlightStep::Kind::kHover;
  h.duration_s = 150;
  p.steps.push_back(h);
  const auto tr = simulateFlight(p, 100);
  const int64_t at = 20'000'000'000;
  const std::vector<Vec3> route{Vec3(45, -50, -9), Vec3(30, 22, -9)};  // 1 m lower than it hovers
  const auto s = spliceRoute(tr, at, route, 4, p, 100, 3);
  REQUIRE(s.size() > 100);
  for (size_t i = 0; i < s.size() && s[i].stamp_ns <= at; ++i) CHECK(s[i].pose.position == tr[i].pose.position);
  double worst = 0;
  for (size_t i = 1; i < s.size(); ++i) worst = std::max(worst, (s[i].pose.position - s[i - 1].pose.position).norm());
  CHECK(worst < 0.1);  // 100 Hz at ~4 m/s: no jump anywhere
  CHECK((s.back().pose.position - route.back()).norm() < 0.5);
  CHECK(s.back().stamp_ns < at + 60'000'000'000LL);  // flown and hovered 3 s, then over (not an hour of hover)
}

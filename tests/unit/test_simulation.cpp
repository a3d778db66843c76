#include "helimap/core/flight.hpp"
#include "helimap/core/nav_log.hpp"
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

TEST_CASE("world boxes lifted off the ground (base) and present only for a while", "[unit][sim]") {
  World w;
  Building wire{"wire", 10, 0, 0.2, 40, 0.2, 0};
  wire.base = 6.0;  // z from -6.2 to -6.0
  Building van{"van", 20, 0, 4, 2, 2, 0};
  van.present_until_s = 30;
  w.buildings = {wire, van};
  CHECK(w.raycast(Vec3(0, 0, -6.1), Vec3(1, 0, 0), 100).value() == Approx(9.9));
  CHECK_FALSE(w.raycast(Vec3(0, 0, -5.9), Vec3(1, 0, 0), 9.99).has_value());  // under the wire: free
  CHECK(w.solid(Vec3(10, 0, -6.1)));
  CHECK_FALSE(w.solid(Vec3(10, 0, -3)));
  CHECK(w.touches(Box{Vec3(9.5, 0, -6.5), Vec3(10, 0.5, -6)}));
  CHECK_FALSE(w.touches(Box{Vec3(9.5, 0, -5.5), Vec3(10, 0.5, -5)}));
  // the van is there until 30 s, then gone
  CHECK(w.raycast(Vec3(0, 0, -1), Vec3(1, 0, 0), 100, 10.0).value() == Approx(18));
  CHECK_FALSE(w.raycast(Vec3(0, 0, -1), Vec3(1, 0, 0), 100, 31.0).has_value());
  CHECK(w.timed());
  CHECK(w.at(31.0).buildings.size() == 1);
  CHECK(w.at(10.0).buildings.size() == 2);
}

TEST_CASE("nav log: the optional position_sigma_m and quality columns, checked row by row", "[unit][sim]") {
  const auto plain = parseNavLog("t,north,east,down,roll,pitch,yaw\n0,1,2,-3,0,0,0\n", "a.csv");
  REQUIRE(plain.rows.size() == 1);
  CHECK_FALSE(plain.has_quality);
  CHECK(plain.rows[0].quality == 0);
  const auto q = parseNavLog(
      "t,north,east,down,roll,pitch,yaw,position_sigma_m,quality\n0,1,2,-3,0,0,0,0.05,0\n0.01,1,2,-3,0,0,0,1.5,1\n"
      "0.02,1,2,-3,0,0,0,0,2\n0.03,1,2,-3,0,0,0,0.1,7\n0.04,1,2,-3,0,0,0\n",
      "q.csv");
  CHECK(q.has_quality);
  REQUIRE(q.rows.size() == 3);
  CHECK(q.rows[1].position_sigma_m == Approx(1.5));
  CHECK(q.rows[1].quality == 1);
  CHECK(q.rows[2].quality == 2);
  REQUIRE(q.errors.size() == 2);
  CHECK_THAT(q.errors[0], Catch::Contains("q.csv:5:") && Catch::Contains("quality"));
  CHECK_THAT(q.errors[1], Catch::Contains("q.csv:6:") && Catch::Contains("expected 9 numbers"));
  // the simulated estimate knows its drift: sigma grows through a dropout and shrinks after
  FlightPlan plan;
  plan.start = Vec3(0, 0, -1);
  FlightStep hover;
  hover.kind = FlightStep::Kind::kHover;
  hover.duration_s = 30;
  plan.steps.push_back(hover);
  NavNoise nz;
  nz.gps_dropouts.push_back({5, 10});
  const auto est = addNavError(simulateFlight(plan, 10), nz);
  REQUIRE(est.size() > 200);
  CHECK(est[20].position_sigma_m == Approx(nz.position_sigma_m));
  CHECK(est[140].degraded);
  CHECK(est[140].position_sigma_m ==
        Approx(std::hypot(nz.position_sigma_m, nz.drift_rate_mps * std::sqrt(9.0))).epsilon(0.02));
  CHECK_FALSE(est[250].degraded);
  CHECK(est[250].position_sigma_m < 0.2);
}

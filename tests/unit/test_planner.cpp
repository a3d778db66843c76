// Path planning on the kd-tree: maps with known answers.
#include "helimap/core/planner.hpp"

#include <catch2/catch.hpp>

using namespace helimap::core;

namespace {
KdTree wallMap(bool gap) {
  KdTreeOptions o;
  o.initial_box = {Vec3(-32, -32, -16), Vec3(32, 32, 16)};
  o.min_cell_size_m = 0.5;
  KdTree t(o);
  t.addBox({Vec3(-30, -30, -10), Vec3(30, 30, 0)}, -1992);  // known free volume above the ground
  // a wall across x = 0, full height of the free volume, with a 4 m gap at y in [10, 14)
  t.addBox({Vec3(-0.5, -30, -10), Vec3(0.5, gap ? 10 : 30, 0)}, 3476);
  if (gap) t.addBox({Vec3(-0.5, 14, -10), Vec3(0.5, 30, 0)}, 3476);
  t.conglomerate();
  return t;
}
}  // namespace

TEST_CASE("plan: through the gap in a wall, keeping the clearance", "[unit][planner]") {
  const KdTree t = wallMap(true);
  PlanOptions o;
  o.resolution_m = 0.5;
  o.clearance_m = 1.0;
  const auto p = planPath(t, Vec3(-10, 0, -5), Vec3(10, 0, -5), o);
  REQUIRE(p);
  // it must pass the wall's plane inside the gap, at least 1 m from its edges
  bool crossed = false;
  for (size_t i = 1; i < p->waypoints.size(); ++i) {
    const Vec3 a = p->waypoints[i - 1], b = p->waypoints[i];
    if ((a.x() < 0) != (b.x() < 0)) {
      const double t0 = -a.x() / (b.x() - a.x());
      const double y = a.y() + t0 * (b.y() - a.y());
      CHECK(y > 10 + 1.0 - 0.5);
      CHECK(y < 14 - 1.0 + 0.5);
      crossed = true;
    }
  }
  CHECK(crossed);
  CHECK(p->length_m > 20.0);  // longer than the straight line, which the wall blocks
  for (const auto& w : p->waypoints) {
    const auto c = t.clearance(w, 0.9);
    CHECK_FALSE(c);  // no obstacle within 0.9 m of a waypoint
  }
}

TEST_CASE("plan: no path exists when the wall is closed, or the goal is unknown and unknown is blocked",
          "[unit][planner]") {
  const KdTree closed = wallMap(false);
  PlanOptions o;
  o.resolution_m = 0.5;
  CHECK_FALSE(planPath(closed, Vec3(-10, 0, -5), Vec3(10, 0, -5), o));
  const KdTree open = wallMap(true);
  // the goal lies in unknown space (below the free volume's floor? no: outside it, z = -12)
  CHECK_FALSE(planPath(open, Vec3(-10, 0, -5), Vec3(-10, 0, -12), o));
  o.unknown_is_free = true;
  CHECK(planPath(open, Vec3(-10, 0, -5), Vec3(-10, 0, -12), o));
  o.max_cells = 10;
  CHECK_THROWS_AS(planPath(open, Vec3(-10, 0, -5), Vec3(10, 0, -5), o), std::invalid_argument);
}

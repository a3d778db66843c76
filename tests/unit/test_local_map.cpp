// Local map (thesis chapter 6): moving, traversal, update rules, rejection,
// conglomeration, seeding.
#include "helimap/core/local_map.hpp"
#include "helimap/core/prior_verify.hpp"

#include <catch2/catch.hpp>

#include <random>
#include <set>
#include <tuple>
#include <vector>

using namespace helimap::core;

namespace {
LocalMapOptions smallOptions() {
  LocalMapOptions o;
  o.dims = {10, 10, 3};
  o.cell_size_m = 1.0;
  o.desired_offset_m = Vec3(5.0, 5.0, 1.5);
  o.max_deviation_m = 0.9;
  return o;
}
Quat facing(const Vec3& dir) {
  return Quat::FromTwoVectors(Vec3::UnitX(), dir.normalized());
}
SensorSample sampleAlong(const Vec3& origin, const Vec3& dir, double range, bool no_return = false) {
  SensorSample s;
  s.sensor_pose.position = origin;
  s.sensor_pose.orientation = facing(dir);
  s.range_m = range;
  s.no_return = no_return;
  return s;
}
}  // namespace

TEST_CASE("Figure 6-5: a move of +3 cells in x and -1 in y shifts the content exactly", "[unit][local_map]") {
  LocalMap m(smallOptions());
  m.follow(Vec3(5.5, 5.5, 1.5));
  REQUIRE(m.placed());
  // a square block and a marker, as in the figure
  for (int x = 5; x < 7; ++x)
    for (int y = 2; y < 4; ++y) m.set({x, y, 1}, 42);
  m.set({9, 9, 0}, 7);
  std::vector<std::pair<Box, int32_t>> evicted;
  const bool moved = m.follow(Vec3(8.5, 4.5, 1.5), [&](const Box& b, int32_t v, bool) { evicted.emplace_back(b, v); });
  REQUIRE(moved);
  // the block moves by (-3, +1) in grid coordinates
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 3; ++z) {
        const bool block = x >= 2 && x < 4 && y >= 3 && y < 5 && z == 1;
        const bool marker = x == 6 && y == 10 && z == 0;  // y=10 is outside: the marker left
        (void)marker;
        INFO("cell " << x << "," << y << "," << z);
        CHECK(m.at({x, y, z}) == (block ? 42 : 0));
      }
  // the marker at y=9 moved to y=10: it left the grid and was handed over
  REQUIRE(evicted.size() == 1);
  CHECK(evicted[0].second == 7);
  // the new rows (x = 7..9 and y = 0) are unknown: covered by the loop above
}

TEST_CASE("the ring buffer clears only the entering slabs and hands over leaving cells", "[unit][local_map]") {
  LocalMap m(smallOptions());
  m.follow(Vec3(5.5, 5.5, 1.5));
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 3; ++z) m.set({x, y, z}, 1 + x + 10 * y + 100 * z);
  const Box before = m.cellBox({0, 0, 0});
  size_t n_evicted = 0;
  m.follow(Vec3(7.5, 5.5, 1.5), [&](const Box& b, int32_t v, bool) {
    ++n_evicted;
    CHECK(b.lo.x() < before.lo.x() + 2.0);  // only the two southern slabs leave
    CHECK(v > 0);
  });
  CHECK(n_evicted == 2 * 10 * 3);
  CHECK(m.at({0, 0, 0}) == 1 + 2);  // old x=2 is now x=0
  CHECK(m.at({8, 0, 0}) == 0);
  CHECK(m.at({9, 9, 2}) == 0);
  CHECK(m.stats().moves == 1);
  // a jump larger than the grid clears everything
  n_evicted = 0;
  m.follow(Vec3(100.5, 100.5, 1.5), [&](const Box&, int32_t, bool) { ++n_evicted; });
  CHECK(n_evicted == 8 * 10 * 3);
  size_t known = 0;
  m.forEachKnown([&](const Idx3&, int32_t) { ++known; });
  CHECK(known == 0);
}

TEST_CASE("small perturbations within max_deviation do not move the map", "[unit][local_map]") {
  LocalMap m(smallOptions());
  m.follow(Vec3(6, 6, 1.5));  // exactly at the desired offset
  const Vec3 o = m.origin();
  CHECK_FALSE(m.follow(Vec3(6.4, 5.6, 1.7)));  // 0.6 m < max_deviation 0.9 m
  CHECK(m.origin() == o);
  CHECK(m.sensorOffset().isApprox(Vec3(6.4, 5.6, 1.7) - o));
}

TEST_CASE("exact traversal visits every cell a ray crosses, Bresenham skips about half",
          "[unit][local_map][traversal]") {
  auto run = [](Traversal t, const Vec3& a, const Vec3& b) {
    LocalMapOptions o = smallOptions();
    o.dims = {40, 40, 40};
    o.desired_offset_m = Vec3(20, 20, 20);
    o.traversal = t;
    o.rule = UpdateRule::kThesis;
    o.hit_points = 1;
    o.miss_points = 1;  // count visits
    LocalMap m(o);
    m.follow(Vec3(20, 20, 20));
    m.insertSegment(m.origin() + a, m.origin() + b, true);
    std::set<std::array<int, 3>> cells;
    m.forEachKnown([&](const Idx3& i, int32_t) { cells.insert(i); });
    return cells;
  };
  const Vec3 a(2.5, 3.5, 4.5), b(30.5, 17.5, 9.5);  // |d| = (28, 14, 5) cells
  const auto exact = run(Traversal::kExact, a, b);
  const auto bres = run(Traversal::kBresenham, a, b);
  // Exact: the segment between cell centres crosses 28 + 14 + 5 boundaries.
  CHECK(exact.size() == 28 + 14 + 5 + 1);
  // Bresenham: one cell per step of the dominant axis.
  CHECK(bres.size() == 28 + 1);
  // Every Bresenham cell is ... not necessarily crossed; but the exact set is
  // a superset in count: it marks about twice as many cells.
  CHECK(double(bres.size()) / double(exact.size()) < 0.65);
  // The exact cells are 26-connected face neighbours: consecutive cells share a face.
}

TEST_CASE("Bresenham lets a ray slip through a diagonal wall, the exact traversal does not",
          "[unit][local_map][traversal]") {
  for (Traversal t : {Traversal::kBresenham, Traversal::kExact}) {
    LocalMapOptions o = smallOptions();
    o.dims = {20, 20, 1};
    o.desired_offset_m = Vec3(10, 10, 0.5);
    o.traversal = t;
    o.rule = UpdateRule::kThesis;
    LocalMap m(o);
    m.follow(Vec3(10, 10, 0.5));
    // a one-cell-thick diagonal wall: cells (i, 19 - i)
    for (int i = 0; i < 20; ++i) m.set({i, 19 - i, 0}, 1000);
    // a ray along the wall's normal direction crossing it between cell centres
    const Vec3 a = m.origin() + Vec3(2.2, 2.6, 0.5), b = m.origin() + Vec3(17.6, 17.2, 0.5);
    m.insertSegment(a, b, true);
    int touched_wall = 0;
    for (int i = 0; i < 20; ++i) touched_wall += (m.at({i, 19 - i, 0}) != 1000);
    if (t == Traversal::kBresenham)
      CHECK(touched_wall == 0);  // slipped through: the wall cells were never visited
    else
      CHECK(touched_wall >= 1);
  }
}

TEST_CASE("rays are clipped to the grid exactly, including rays that start outside it",
          "[unit][local_map][traversal]") {
  LocalMapOptions o = smallOptions();
  o.rule = UpdateRule::kThesis;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  // starts 5 m south of the grid, ends inside
  m.insertSegment(m.origin() + Vec3(-5, 2.5, 1.5), m.origin() + Vec3(3.5, 2.5, 1.5), true);
  CHECK(m.at({0, 2, 1}) == -1);
  CHECK(m.at({2, 2, 1}) == -1);
  CHECK(m.at({3, 2, 1}) == 3);
  CHECK(m.at({4, 2, 1}) == 0);
  // passes entirely outside
  const auto before = m.stats().outside_grid;
  m.insertSegment(m.origin() + Vec3(-5, -5, 1.5), m.origin() + Vec3(-1, 20, 1.5), true);
  CHECK(m.stats().outside_grid == before + 1);
  // ends outside: everything inside is free, no hit is marked
  m.insertSegment(m.origin() + Vec3(0.5, 7.5, 1.5), m.origin() + Vec3(30, 7.5, 1.5), true);
  for (int x = 0; x < 10; ++x) CHECK(m.at({x, 7, 1}) == -1);
}

TEST_CASE("sample integration rejects bad samples by reason and treats max range as a miss", "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.rule = UpdateRule::kThesis;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  SensorLimits lim;
  lim.min_range_m = 0.5;
  lim.max_range_m = 3.0;
  std::vector<SensorSample> s{
      sampleAlong(Vec3(5.5, 5.5, 1.5), Vec3::UnitX(), 2.2),           // hit
      sampleAlong(Vec3(5.5, 5.5, 1.5), Vec3::UnitY(), 9.0),           // beyond max: miss to 3 m
      sampleAlong(Vec3(5.5, 5.5, 1.5), -Vec3::UnitY(), 0.2),          // too short
      sampleAlong(Vec3(5.5, 5.5, 1.5), Vec3::UnitX(), std::nan("")),  // NaN
      sampleAlong(Vec3(5.5, 5.5, 1.5), -Vec3::UnitX(), 0, true),      // no return: miss
  };
  s.push_back(s[0]);
  s.back().azimuth_rad = 2.5;  // outside the field of view
  s.push_back(s[0]);
  s.back().sensor_pose.position.x() = std::numeric_limits<double>::infinity();
  std::vector<SampleResult> r(s.size());
  m.integrate(s, lim, r);
  CHECK(r[0] == SampleResult::kHit);
  CHECK(r[1] == SampleResult::kMiss);
  CHECK(r[2] == SampleResult::kRejectedRangeLow);
  CHECK(r[3] == SampleResult::kRejectedNonFinite);
  CHECK(r[4] == SampleResult::kMiss);
  CHECK(r[5] == SampleResult::kRejectedAngle);
  CHECK(r[6] == SampleResult::kRejectedNonFinite);
  CHECK(m.stats().rejected_non_finite == 2);
  CHECK(m.stats().rejected_angle == 1);
  CHECK(m.stats().rejected_range_low == 1);
  CHECK(m.valueAt(Vec3(7.7, 5.5, 1.5)) == 3);  // hit cell at 5.5 + 2.2 = 7.7
  // miss carves exactly to max range: y from 5.5 to 8.5, the end cell free too
  CHECK(m.valueAt(Vec3(5.5, 8.2, 1.5)) == -1);
  CHECK(m.valueAt(Vec3(5.5, 9.2, 1.5)) == 0);
}

TEST_CASE("clamped batch mode: one update per cell per batch, the end point wins, moved obstacles are forgotten",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kBatch;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  SensorLimits lim;
  lim.max_range_m = 20;
  // two rays in one batch: one ends in cell x=8, the other passes through it
  std::vector<SensorSample> batch{sampleAlong(Vec3(5.5, 5.5, 1.5), Vec3::UnitX(), 2.9),
                                  sampleAlong(Vec3(5.5, 5.5, 1.5), Vec3::UnitX(), 4.0)};
  m.integrate(batch, lim);
  const Vec3 obstacle(8.4, 5.5, 1.5);
  CHECK(m.valueAt(obstacle) == o.clamped.hit);              // end point wins over the free pass
  CHECK(m.valueAt(Vec3(6.5, 5.5, 1.5)) == o.clamped.miss);  // visited twice, updated once
  // saturate the obstacle, then remove it: it is forgotten after a bounded number of misses
  for (int i = 0; i < 20; ++i) m.integrate(std::vector{batch[0]}, lim);
  CHECK(m.valueAt(obstacle) == o.clamped.max);
  int batches = 0;
  while (*m.valueAt(obstacle) > 0 && batches < 100) {
    m.integrate(std::vector{batch[1]}, lim);
    ++batches;
  }
  // ceil(3476 / 405) = 9 misses bring the clamped maximum below zero
  CHECK(batches == 9);
  CHECK(m.valueAt(Vec3(9.5, 5.5, 1.5)) == o.clamped.max);
  // the thesis rule instead keeps the sum: 21 hits at +3 need 63 misses
}

TEST_CASE("clamped batch mode: a pass that goes on or ends just behind beats a lone end point, a near pass does not",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kBatch;
  o.clamped.pass_through_m = 4.0;
  o.clamped.end_uncertainty_m = 0.07;
  SensorLimits lim;
  lim.max_range_m = 20;
  const Vec3 s(5.5, 5.5, 1.5), cell8(8.4, 5.5, 1.5);  // cell x=8 spans 2.5..3.5 m along the ray
  auto run = [&](std::vector<SensorSample> batch) {
    LocalMap m(o);
    m.follow(s);
    m.integrate(batch, lim);
    return *m.valueAt(cell8);
  };
  const auto lone = sampleAlong(s, Vec3::UnitX(), 2.9);
  // a ray with no return goes on for ever: the lone end point was spurious
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 0, true)}) == o.clamped.miss);
  // a return 8 m away left the cell 4.5 m before its end (> pass_through_m): it went on
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 8.0)}) == o.clamped.miss);
  // a return 0.05 m behind the cell (< end_uncertainty_m): the surface is behind it
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 3.55)}) == o.clamped.miss);
  // a return 0.6 m behind: a near pass (a beam grazing the same surface), the end point stands
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 4.1)}) == o.clamped.hit);
  // two end points in one batch stand against any pass
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 2.7), sampleAlong(s, Vec3::UnitX(), 8.0)}) == o.clamped.hit);
  // a ray with no return clears an end point in the last cell it crosses in the grid too
  {
    LocalMap m(o);
    m.follow(s);
    const Vec3 edge(10.5, 5.5, 1.5);  // the grid's last cell along +x
    REQUIRE(m.valueAt(edge));
    REQUIRE_FALSE(m.valueAt(edge + Vec3(1, 0, 0)));
    m.integrate(std::vector{sampleAlong(s, Vec3::UnitX(), 5.0), sampleAlong(s, Vec3::UnitX(), 0, true)}, lim);
    CHECK(*m.valueAt(edge) == o.clamped.miss);
  }
  // negative pass_through_m and 0 end_uncertainty_m: only a ray without an end clears an end point
  o.clamped.pass_through_m = -1;
  o.clamped.end_uncertainty_m = 0;
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 8.0)}) == o.clamped.hit);
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 3.55)}) == o.clamped.hit);
  CHECK(run({lone, sampleAlong(s, Vec3::UnitX(), 0, true)}) == o.clamped.miss);
}

TEST_CASE("clamped visit mode: every pass counts by where its beam ended, an end point counts once confirmed",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kVisit;
  o.clamped.pass_through_m = 4.0;
  o.clamped.end_uncertainty_m = 0.1;
  o.clamped.near_weight = 0.25;
  o.clamped.behind_weight = 1.5;
  o.clamped.confirm_s = 1.0;
  SensorLimits lim;
  lim.max_range_m = 20;
  const Vec3 s(5.5, 5.5, 1.5), cell8(8.4, 5.5, 1.5);  // cell x=8 spans 2.5..3.5 m along +x
  const Vec3 x = Vec3::UnitX();
  const auto miss = [&](double k) { return static_cast<int32_t>(std::lround(o.clamped.miss * k)); };
  auto pass = [&](const SensorSample& ray) {
    LocalMap m(o);
    m.follow(s);
    m.integrate(std::vector{ray}, lim);
    return *m.valueAt(cell8);
  };
  CHECK(pass(sampleAlong(s, x, 0, true)) == o.clamped.miss);  // no return: a whole miss
  CHECK(pass(sampleAlong(s, x, 8.0)) == o.clamped.miss);      // went on 4.5 m beyond the cell: a whole miss
  CHECK(pass(sampleAlong(s, x, 3.55)) == miss(1.5));          // ended 0.05 m behind it: behind_weight
  CHECK(pass(sampleAlong(s, x, 4.1)) == miss(0.25));          // ended 0.6 m beyond (grazing): near_weight
  o.clamped.near_weight = 0;
  CHECK(pass(sampleAlong(s, x, 4.1)) == 0);  // a near pass that counts nothing leaves the cell unknown
  o.clamped.near_weight = 0.25;

  LocalMap m(o);
  m.follow(s);
  m.setTime(10.0);
  m.integrate(std::vector{sampleAlong(s, x, 2.9)}, lim);
  CHECK(*m.valueAt(cell8) == 0);  // a lone end point waits for a second one
  CHECK(m.pendingHits() == 1);
  m.setTime(10.5);
  // the next one ends in the neighbouring cell (y 6..7) without crossing cell 8: both count
  const Vec3 side(8.4, 6.5, 1.5);
  m.integrate(std::vector{sampleAlong(s, Vec3(1, 0.35, 0).normalized(), 3.0)}, lim);
  CHECK(*m.valueAt(cell8) == o.clamped.hit);
  CHECK(*m.valueAt(side) == o.clamped.hit);
  CHECK(m.pendingHits() == 0);
  CHECK(m.stats().hits_confirmed == 1);
  // next to an obstacle an end point counts at once
  m.integrate(std::vector{sampleAlong(s, x, 3.9)}, lim);
  CHECK(*m.valueAt(Vec3(9.4, 5.5, 1.5)) == o.clamped.hit);
  // a lone one in open space is dropped after confirm_s; one after that waits afresh
  const Vec3 lone(2.6, 5.5, 1.5);
  m.integrate(std::vector{sampleAlong(s, -x, 2.9)}, lim);
  CHECK(m.pendingHits() == 1);
  m.setTime(11.6);
  CHECK(m.pendingHits() == 0);
  CHECK(m.stats().hits_unconfirmed == 1);
  m.integrate(std::vector{sampleAlong(s, -x, 2.8)}, lim);
  CHECK(*m.valueAt(lone) == 0);
  CHECK(m.pendingHits() == 1);
  // an unconfirmed end point whose cell leaves the grid is dropped with it
  m.follow(Vec3(8.5, 5.5, 1.5));  // three cells north: x 1..3 leave
  CHECK(m.pendingHits() == 0);
  CHECK(m.stats().hits_unconfirmed == 2);
  // confirm_s 0: every end point at once
  o.clamped.confirm_s = 0;
  LocalMap now(o);
  now.follow(s);
  now.integrate(std::vector{sampleAlong(s, x, 2.9)}, lim);
  CHECK(*now.valueAt(cell8) == o.clamped.hit);
}

TEST_CASE("clamped visit mode: waiting end points: uncertain poses, a cell that waits again, a move",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kVisit;
  o.clamped.confirm_s = 1.0;
  SensorLimits lim;
  lim.max_range_m = 20;
  const Vec3 s(5.5, 5.5, 1.5), x = Vec3::UnitX(), cell8(8.4, 5.5, 1.5);
  const auto side = sampleAlong(s, Vec3(1, 0.35, 0).normalized(), 3.0);  // ends in the cell beside cell 8
  {
    // an end point on an uncertain pose neither waits nor confirms: it never makes an obstacle
    LocalMap m(o);
    m.follow(s);
    m.setWeight(0.5);
    m.integrate(std::vector{sampleAlong(s, x, 2.9)}, lim);
    CHECK(m.pendingHits() == 0);
    CHECK(*m.valueAt(cell8) == 0);
    m.setWeight(1);
    m.integrate(std::vector{side}, lim);
    CHECK(m.pendingHits() == 1);  // alone: the weighted one did not confirm it
    CHECK(*m.valueAt(cell8) == 0);
    // and a weighted end point beside a waiting one leaves it waiting
    m.setWeight(0.5);
    m.integrate(std::vector{sampleAlong(s, x, 2.9)}, lim);
    CHECK(m.pendingHits() == 1);
  }
  {
    // a confirmed cell that is cleared and waits again keeps its own time
    LocalMap m(o);
    m.follow(s);
    m.setTime(0);
    m.integrate(std::vector{sampleAlong(s, x, 2.9), sampleAlong(s, x, 2.7)}, lim);
    REQUIRE(*m.valueAt(cell8) == 2 * o.clamped.hit);
    for (int i = 0; i < 5; ++i) m.integrate(std::vector{sampleAlong(s, x, 8.0)}, lim);  // beams through it
    REQUIRE(*m.valueAt(cell8) < 0);
    m.setTime(0.6);
    m.integrate(std::vector{sampleAlong(s, x, 2.9)}, lim);
    CHECK(m.pendingHits() == 1);
    m.setTime(1.01);  // the first end point's time is over, not this one's
    CHECK(m.pendingHits() == 1);
    CHECK(m.stats().hits_unconfirmed == 0);
    m.setTime(1.2);
    const int32_t before = *m.valueAt(cell8);
    m.integrate(std::vector{side}, lim);
    CHECK(*m.valueAt(cell8) == before + o.clamped.hit);
    CHECK(m.pendingHits() == 0);
    // a confirmed cell leaving the grid is not counted unconfirmed
    m.follow(Vec3(0.5, 5.5, 1.5));  // five cells south: x 7..10 leave
    CHECK(m.stats().hits_unconfirmed == 0);
  }
}

TEST_CASE("clamped visit mode: a saturated obstacle that moves away is forgotten after a bounded number of misses",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kVisit;
  LocalMap m(o);
  const Vec3 s(5.5, 5.5, 1.5), cell8(8.4, 5.5, 1.5);
  m.follow(s);
  SensorLimits lim;
  lim.max_range_m = 20;
  // two end points in the cell per batch (the second confirms the first), until the clamp
  for (int i = 0; i < 5; ++i)
    m.integrate(std::vector{sampleAlong(s, Vec3::UnitX(), 2.9), sampleAlong(s, Vec3::UnitX(), 2.7)}, lim);
  CHECK(*m.valueAt(cell8) == o.clamped.max);
  int rays = 0;
  while (*m.valueAt(cell8) > 0 && rays < 100) {
    m.integrate(std::vector{sampleAlong(s, Vec3::UnitX(), 8.0)}, lim);  // beams going on through it
    ++rays;
  }
  CHECK(rays == 9);  // ceil(3476 / 405)
}

TEST_CASE("clamped visit mode: a ray without a return clears up to the first obstacle it meets, not through it",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.clamped.mode = ClampedMode::kVisit;
  const Vec3 s(5.5, 5.5, 1.5), cell8(8.4, 5.5, 1.5), behind(9.5, 5.5, 1.5), before(7.5, 5.5, 1.5);
  SensorLimits lim;
  lim.max_range_m = 20;
  for (bool stops : {true, false}) {
    o.clamped.miss_stops_at_obstacle = stops;
    LocalMap m(o);
    m.follow(s);
    m.integrate(std::vector{sampleAlong(s, Vec3::UnitX(), 2.9), sampleAlong(s, Vec3::UnitX(), 2.7)}, lim);
    REQUIRE(*m.valueAt(cell8) == 2 * o.clamped.hit);
    const int32_t before_v = *m.valueAt(before);
    m.integrate(std::vector{sampleAlong(s, Vec3::UnitX(), 0, true)}, lim);
    CHECK(*m.valueAt(before) == before_v + o.clamped.miss);          // free space up to it is cleared
    CHECK(*m.valueAt(cell8) == 2 * o.clamped.hit + o.clamped.miss);  // the obstacle counts the miss
    CHECK(*m.valueAt(behind) == (stops ? 0 : o.clamped.miss));       // behind it: nothing (or cleared)
  }
}

TEST_CASE("local conglomeration exports every known cell once, as boxes of equal value", "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.rule = UpdateRule::kThesis;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  std::mt19937 rng(3);
  for (int x = 0; x < 10; ++x)
    for (int y = 0; y < 10; ++y)
      for (int z = 0; z < 3; ++z) m.set({x, y, z}, (x < 6 && y > 2) ? -4 : int(rng() % 3));
  for (int32_t tol : {0, 1, 3}) {
    const auto boxes = m.conglomerate(tol);
    std::vector<int> count(300, 0);
    for (const auto& b : boxes)
      for (int x = b.lo[0]; x < b.hi[0]; ++x)
        for (int y = b.lo[1]; y < b.hi[1]; ++y)
          for (int z = b.lo[2]; z < b.hi[2]; ++z) {
            ++count[x * 30 + y * 3 + z];
            if (tol == 0) CHECK(m.at({x, y, z}) == b.value);
            CHECK(std::abs(m.at({x, y, z}) - b.value) <= 2 * tol);
          }
    for (int x = 0; x < 10; ++x)
      for (int y = 0; y < 10; ++y)
        for (int z = 0; z < 3; ++z) CHECK(count[x * 30 + y * 3 + z] == (m.at({x, y, z}) != 0 ? 1 : 0));
    if (tol == 0) {
      // the uniform -4 block (6 x 7 x 3 cells) becomes a single box
      bool found = false;
      for (const auto& b : boxes)
        found |= (b.value == -4 && b.hi[0] - b.lo[0] == 6 && b.hi[1] - b.lo[1] == 7 && b.hi[2] - b.lo[2] == 3);
      CHECK(found);
      CHECK(boxes.size() < 300u / 2);
    }
  }
}

TEST_CASE("a-priori seeding fills the prior layer of entering cells, never the own evidence that is exported",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  auto seed = [](const Box& b) { return b.lo.x() >= 10.0 ? 500 : 0; };
  m.follow(Vec3(8.5, 5.5, 1.5), {}, seed);
  // cells with world x >= 10 entered (grid x 7..9) and carry the prior
  CHECK(m.prior({9, 0, 0}) == 500);
  CHECK(m.fused({9, 0, 0}) == 500);
  CHECK(m.at({9, 0, 0}) == 0);
  CHECK(m.prior({6, 0, 0}) == 0);
  CHECK_FALSE(m.observed({9, 0, 0}));
  CHECK(m.conglomerate(0, true).empty());
  CHECK(m.conglomerate(0, false).empty());  // nothing of the prior is ever handed on
  // the own sensor observes a seeded cell: from then on the cell is its own evidence only
  const Box c = m.cellBox({9, 2, 0});
  m.beginBatch();
  m.insertSegment(c.center() - Vec3(3, 0, 0), c.center() + Vec3(3, 0, 0), false);  // a free pass through it
  m.endBatch();
  CHECK(m.observed({9, 2, 0}));
  CHECK(m.at({9, 2, 0}) < 0);  // own miss, not 500 + miss
  CHECK(m.fused({9, 2, 0}) == m.at({9, 2, 0}));
  CHECK(m.fused({9, 0, 0}) == 500);  // still unobserved
  // a shared-map change refreshes the prior of the cells it covers
  CHECK(m.setPrior(m.cellBox({8, 1, 1}), -300) == 1);
  CHECK(m.fused({8, 1, 1}) == -300);
  CHECK(m.conglomerate(0, false).size() >= 1);  // only the observed cell(s)
  for (const auto& b : m.conglomerate(0, false)) CHECK(b.value < 0);
}

TEST_CASE("reinitialize changes dimensions and cell size while running", "[unit][local_map]") {
  LocalMap m(smallOptions());
  m.follow(Vec3(5.5, 5.5, 1.5));
  m.set({1, 1, 1}, 9);
  LocalMapOptions o = smallOptions();
  o.dims = {20, 20, 4};
  o.cell_size_m = 0.5;
  m.reinitialize(o);
  CHECK_FALSE(m.placed());
  CHECK(m.cellCount() == 1600);
  o.dims = {0, 1, 1};
  CHECK_THROWS_AS(m.reinitialize(o), std::invalid_argument);
}

TEST_CASE(
    "prior verification: seen-through prior obstacles vanish, unexpected hits are new, agreement is counted, each once",
    "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  // the prior says: an obstacle at grid x 9 (world x >= 10 after the move), nothing elsewhere
  auto seed = [](const Box& b) { return b.lo.x() >= 10.0 ? 2000 : 0; };
  m.follow(Vec3(8.5, 5.5, 1.5), {}, seed);
  PriorVerifier v;
  std::vector<ChangeEvent> ev;
  const Box through = m.cellBox({9, 3, 1});
  for (int i = 0; i < 4; ++i) {  // four free passes through the prior obstacle
    m.beginBatch();
    m.insertSegment(through.center() - Vec3(6, 0, 0), through.center() + Vec3(2, 0, 0), false);
    m.endBatch();
  }
  const Box fresh = m.cellBox({4, 6, 1});
  const Box agree = m.cellBox({9, 7, 1});
  for (int i = 0; i < 3; ++i) {  // hits where the prior had nothing, and where it had the obstacle
    m.beginBatch();
    m.insertSegment(fresh.center() - Vec3(3, 0, 0), fresh.center(), true);
    m.insertSegment(agree.center() - Vec3(3, 0, 0), agree.center(), true);
    m.endBatch();
  }
  v.check(m, ev);
  size_t vanished = 0, fresh_n = 0;
  for (const auto& e : ev) {
    if (e.kind == ChangeKind::kVanished) {
      ++vanished;
      CHECK(e.prior == 2000);
      CHECK(e.own <= -800);
    }
    if (e.kind == ChangeKind::kNew && e.cell.center().isApprox(fresh.center())) ++fresh_n;
  }
  CHECK(vanished >= 1);
  CHECK(fresh_n == 1);
  CHECK(v.confirmed() >= 1);
  CHECK(m.fused({9, 3, 1}) < 0);  // the fused view cleared it
  ev.clear();
  v.check(m, ev);  // the same state again: nothing new to report
  CHECK(ev.empty());
}

TEST_CASE("exact traversal, fixed-point stepping: every cell a densely sampled segment passes through, no more",
          "[unit][local_map][traversal]") {
  // Oracle: 20 000 points along the segment; the cells they fall in must all be
  // visited, and the traversal may add only cells the segment crosses for less
  // than one sampling step (it visits a face-connected chain, so at most a few).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 24.0);
  LocalMapOptions o = smallOptions();
  o.dims = {24, 24, 24};
  o.desired_offset_m = Vec3(12, 12, 12);
  o.rule = UpdateRule::kThesis;
  o.hit_points = 1;
  o.miss_points = 1;
  size_t extra_total = 0;
  for (int k = 0; k < 300; ++k) {
    LocalMap m(o);
    m.follow(Vec3(12, 12, 12));
    // some segments start or end outside the grid: clipping is part of the walk
    const Vec3 a(u(rng) - 4, u(rng), u(rng)), b(u(rng), u(rng) + 4, u(rng));
    m.insertSegment(m.origin() + a, m.origin() + b, true);
    std::set<std::array<int, 3>> walked, sampled;
    m.forEachKnown([&](const Idx3& i, int32_t v) {
      walked.insert(i);
      CHECK(v == 1);  // each cell once
    });
    for (int i = 0; i <= 20000; ++i) {
      const Vec3 p = a + (b - a) * (i / 20000.0);
      std::array<int, 3> c{};
      bool inside = true;
      for (int ax = 0; ax < 3; ++ax) {
        c[ax] = static_cast<int>(std::floor(p[ax]));
        inside = inside && c[ax] >= 0 && c[ax] < 24;
      }
      if (inside) sampled.insert(c);
    }
    for (const auto& c : sampled) CHECK(walked.count(c) == 1);
    extra_total += walked.size() - sampled.size();
  }
  CHECK(extra_total <= 30);  // over 300 segments of ~20 cells
}

TEST_CASE("a cell that leaves the window and changes again is listed once among the changed cells",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.rule = UpdateRule::kClamped;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  m.clearChanged();
  for (int round = 0; round < 50; ++round) {
    // back and forth by 4 cells: the southern cells leave and come back each time
    m.follow(Vec3(round % 2 ? 5.5 : 9.5, 5.5, 1.5));
    m.insertSegment(m.origin() + Vec3(0.5, 0.5, 0.5), m.origin() + Vec3(9.5, 0.5, 0.5), true);
  }
  std::set<std::array<int, 3>> seen;
  size_t reported = 0;
  m.forEachChanged([&](const Idx3& g) {
    ++reported;
    seen.insert(g);
    CHECK(m.at(g) != 0);
  });
  CHECK(reported == seen.size());
  CHECK(reported == 10);  // the row of the last segment
}

TEST_CASE("a move inside a clamped batch (batch mode) applies the batch so far before cells leave",
          "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.rule = UpdateRule::kClamped;
  o.clamped.mode = ClampedMode::kBatch;
  LocalMap m(o);
  m.follow(Vec3(5.5, 5.5, 1.5));
  m.beginBatch();
  m.insertSegment(m.origin() + Vec3(5.5, 5.5, 0.5), m.origin() + Vec3(0.5, 5.5, 0.5), true);  // hit in x = 0
  int32_t evicted_hit = 0;
  const Box hit_cell = m.cellBox({0, 5, 0});
  m.follow(Vec3(8.5, 5.5, 1.5), [&](const Box& b, int32_t v, bool changed) {
    if ((b.lo - hit_cell.lo).norm() < 1e-9) {
      evicted_hit = v;
      CHECK(changed);
    }
  });
  m.insertSegment(m.origin() + Vec3(2.5, 2.5, 0.5), m.origin() + Vec3(6.5, 2.5, 0.5), true);
  // after the move the batch goes on: a second pass through x = 3 is the same one update
  m.insertSegment(m.origin() + Vec3(2.5, 2.5, 0.5), m.origin() + Vec3(4.5, 2.5, 0.5), false);
  m.endBatch();
  CHECK(evicted_hit == o.clamped.hit);
  CHECK(m.at({6, 2, 0}) == o.clamped.hit);
  CHECK(m.at({3, 2, 0}) == o.clamped.miss);
}

TEST_CASE("clamped batch mode: a batch that touches every cell of a small grid, many times over", "[unit][local_map]") {
  LocalMapOptions o = smallOptions();
  o.dims = {4, 4, 1};
  o.desired_offset_m = Vec3(2, 2, 0.5);
  o.rule = UpdateRule::kClamped;
  o.clamped.mode = ClampedMode::kBatch;
  LocalMap m(o);
  m.follow(Vec3(2, 2, 0.5));
  m.beginBatch();
  // rays along every row and column, three times: every cell is touched, most of them again and again
  for (int rep = 0; rep < 3; ++rep)
    for (int k = 0; k < 4; ++k) {
      m.insertSegment(m.origin() + Vec3(k + 0.5, 0.1, 0.5), m.origin() + Vec3(k + 0.5, 3.9, 0.5), false);
      m.insertSegment(m.origin() + Vec3(0.1, k + 0.5, 0.5), m.origin() + Vec3(3.9, k + 0.5, 0.5), false);
    }
  m.endBatch();
  for (int x = 0; x < 4; ++x)
    for (int y = 0; y < 4; ++y) CHECK(m.at({x, y, 0}) == o.clamped.miss);  // one update each
}

TEST_CASE("cells are int16: limits outside its range are refused, the thesis rule saturates at it",
          "[unit][local_map]") {
  LocalMapOptions o;
  o.dims = {8, 8, 4};
  o.clamped.max = 40000;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("cells are int16"));
  o.clamped.max = 3476;
  o.clamped.min = -40000;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("cells are int16"));
  o.clamped.min = -1992;
  o.rule = UpdateRule::kThesis;
  o.hit_points = 70000;
  CHECK_THROWS_WITH(o.validate(), Catch::Contains("hit_points"));
  o.hit_points = 3;
  o.miss_points = -1;
  o.traversal = Traversal::kExact;
  o.cell_size_m = 1.0;
  o.desired_offset_m = Vec3(4, 4, 2);
  LocalMap m(o);
  m.follow(Vec3(4.5, 4.5, 2.5));
  // one end cell hit 12 000 times (+3 each): 36 000 would overflow int16; it holds at +32767
  for (int i = 0; i < 12000; ++i) m.insertSegment(Vec3(4.5, 4.5, 2.5), Vec3(6.5, 4.5, 2.5), true);
  CHECK(m.valueAt(Vec3(6.5, 4.5, 2.5)) == LocalMap::kCellMax);
  // the cell it passes: -1 each, 12 000 times
  CHECK(m.valueAt(Vec3(5.5, 4.5, 2.5)) == -12000);
  // and a value set beyond the range is held to it
  m.set({0, 0, 0}, -100000);
  CHECK(m.at({0, 0, 0}) == LocalMap::kCellMin);
}

TEST_CASE("exact walk: rays stepped 1, 4 or 8 at a time leave the map that rays one by one leave, every rule",
          "[unit][local_map][traversal]") {
  // The first pass steps several rays together (SIMD lanes); the result must not depend on how many.
  // Random segments (some start or end outside the grid, some without a return) and structured ones
  // whose boundary crossings tie (axis-aligned, diagonal through cell corners, from cell corners).
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-3.0, 19.0);
  std::vector<RaySegment> rays;
  for (int k = 0; k < 1500; ++k)
    rays.push_back({Vec3(u(rng), u(rng), u(rng)), Vec3(u(rng), u(rng), u(rng)), k % 3 != 0});
  for (int k = 0; k < 16; ++k) {
    const double c = k;
    rays.push_back({Vec3(0, c, 2), Vec3(16, c, 2), true});               // along x on a cell face
    rays.push_back({Vec3(0, 0, 0), Vec3(16, 16, c), k % 2 == 0});        // through cell corners
    rays.push_back({Vec3(c, c, c), Vec3(16 - c, 3 + c / 2, 16), true});  // from a corner
    rays.push_back({Vec3(c + 0.5, 8, 8), Vec3(c + 0.5, 8, 8), true});    // zero length
  }
  for (const UpdateRule rule : {UpdateRule::kClamped, UpdateRule::kThesis}) {
    for (const ClampedMode mode : {ClampedMode::kVisit, ClampedMode::kBatch}) {
      if (rule == UpdateRule::kThesis && mode == ClampedMode::kBatch) continue;
      LocalMapOptions o;
      o.dims = {16, 16, 16};
      o.cell_size_m = 1.0;
      o.desired_offset_m = Vec3(8, 8, 8);
      o.max_deviation_m = 0.9;
      o.rule = rule;
      o.clamped.mode = mode;
      o.clamped.miss_stops_at_obstacle = true;
      auto run = [&](int lanes, bool one_by_one) {
        LocalMap::forceWalkLanes(lanes);
        LocalMap m(o);
        m.follow(Vec3(8, 8, 8));
        m.follow(Vec3(11.2, 6.7, 9.4));  // the ring buffer wrapped on every axis
        m.setTime(0);
        std::vector<std::pair<Idx3, int32_t>> cells;
        for (int pass = 0; pass < 3; ++pass) {  // again over the same cells: obstacles stop later misses
          std::vector<RaySegment> shifted = rays;
          for (auto& r : shifted) {
            r.origin += m.origin();
            r.end += m.origin();
          }
          m.beginBatch();
          if (one_by_one)
            for (const auto& r : shifted) m.insertSegment(r.origin, r.end, r.hit);
          else
            m.insertSegments(shifted);
          m.endBatch();
          m.setTime(pass + 0.5);
        }
        m.forEachKnown([&](const Idx3& i, int32_t v) { cells.push_back({i, v}); });
        LocalMap::forceWalkLanes(0);
        return std::make_tuple(cells, m.stats().cell_visits, m.stats().outside_grid, m.stats().hits_confirmed);
      };
      const auto reference = run(-1, true);  // the walk in one pass
      CHECK(std::get<0>(reference).size() > 1500);
      CHECK(std::get<2>(reference) > 0);  // some rays miss the grid
      for (const int lanes : {1, 4, 8, 0}) {
        const auto got = run(lanes, lanes == 0);
        INFO("rule " << int(rule) << " mode " << int(mode) << " lanes " << lanes << " (this processor: up to "
                     << LocalMap::walkLanes() << ")");
        CHECK(std::get<0>(got) == std::get<0>(reference));
        CHECK(std::get<1>(got) == std::get<1>(reference));
        CHECK(std::get<2>(got) == std::get<2>(reference));
        CHECK(std::get<3>(got) == std::get<3>(reference));
      }
    }
  }
}

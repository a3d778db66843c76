// core::VehicleMapper (the replay's and the bench's path) equals the two
// stages connected as the processes connect them (boxes as float32 on the
// wire, evicted and window updates as separate messages).
#include "helimap/core/pipeline.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/core/world.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

using namespace helimap::core;

namespace {

std::vector<ValuedBox> throughWire(std::span<const ValuedBox> in) {
  std::vector<ValuedBox> out;
  for (const auto& b : in) {
    ValuedBox w = b;
    for (int i = 0; i < 3; ++i) {
      w.box.lo[i] = static_cast<float>(b.box.lo[i]);
      w.box.hi[i] = static_cast<float>(b.box.hi[i]);
    }
    out.push_back(w);
  }
  return out;
}

}  // namespace

TEST_CASE("pipeline: one process (VehicleMapper) and two stages over the wire build the same global map",
          "[unit][pipeline]") {
  for (AddMode mode : {AddMode::kSet, AddMode::kAdd}) {
    LocalStageOptions ls;
    ls.local_map.dims = {40, 40, 8};
    ls.local_map.cell_size_m = 0.5;
    ls.local_map.desired_offset_m = Vec3(10, 10, 2);
    ls.local_map.max_deviation_m = 1.0;
    ls.snapshot_changed_only = mode == AddMode::kSet;
    if (mode == AddMode::kAdd) ls.local_map.rule = UpdateRule::kThesis;
    GlobalStageOptions gs;
    gs.tree.initial_box = {Vec3(-64, -64, -16), Vec3(64, 64, 16)};
    gs.tree.min_cell_size_m = 0.5;
    gs.tree.add_mode = mode;
    gs.conglomerate_every = 2;
    VehicleMapper one(ls, gs);
    LocalPipeline local(ls);
    GlobalPipeline global(gs);
    auto ev = [&](std::span<const ValuedBox> b) { global.applyEvicted(throughWire(b)); };
    auto win = [&](std::span<const ValuedBox> b) { global.applyWindow(throughWire(b)); };
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> az(-1.3, 1.3), rg(1.0, 15.0);
    // the vehicle flies north at 5 m/s past random returns; poses at 100 Hz
    for (int k = 0; k <= 3000; ++k) {
      StampedPose p{static_cast<int64_t>(k) * 10'000'000,
                    {Vec3(0.05 * k, 0.01 * k, -3), Quat(rotationFromRpy(0, 0, 0.001 * k))}};
      one.pushPose(p);
      local.pushPose(p);
    }
    const Pose mount{Vec3(0.2, 0, 0.1), Quat(rotationFromRpy(0, -0.05, 0))};
    SensorLimits lim;
    lim.max_range_m = 16;
    std::vector<TimedSample> batch;
    for (int b = 0; b < 1000; ++b) {
      batch.clear();
      for (int i = 0; i < 25; ++i) {
        TimedSample s;
        s.stamp_ns = (static_cast<int64_t>(b) * 25 + i) * 2'000'000;
        s.azimuth_rad = az(rng);
        s.range_m = rg(rng);
        s.no_return = i % 9 == 0;
        if (s.no_return) s.range_m = 16;
        batch.push_back(s);
      }
      const auto c1 = one.integrate(batch, mount, lim);
      const auto c2 = local.integrate(batch, mount, lim, ev, win);
      REQUIRE(c1.by_result == c2.by_result);
    }
    one.finish();
    local.finish([&](std::span<const ValuedBox> b) { global.applyFinal(throughWire(b)); });
    global.conglomerate();
    INFO("mode " << (mode == AddMode::kSet ? "set" : "add") << ", leaves " << one.tree().leafCount());
    CHECK(one.tree().leafCount() > 100);
    CHECK(one.tree().sameFunction(global.tree()));
    CHECK(one.local().map().stats().moves > 10);  // the grid moved: evictions were exercised
    if (mode == AddMode::kSet) CHECK(global.stats().evictions > 0);
  }
}

TEST_CASE("pipeline: samples without a pose are counted, never integrated", "[unit][pipeline]") {
  LocalStageOptions ls;
  GlobalStageOptions gs;
  VehicleMapper m(ls, gs);
  m.pushPose({0, {Vec3(0, 0, -3), Quat::Identity()}});
  m.pushPose({100'000'000, {Vec3(1, 0, -3), Quat::Identity()}});
  std::vector<TimedSample> batch(10);
  for (int i = 0; i < 10; ++i) {
    batch[i].stamp_ns = i < 5 ? 50'000'000 : 900'000'000;  // the second half is 800 ms past the last pose
    batch[i].range_m = 5;
  }
  const auto c = m.integrate(batch, Pose{}, SensorLimits{});
  CHECK(c.no_pose == 5);
  CHECK(c.of(SampleResult::kHit) == 5);
  CHECK(m.local().posesCover(140'000'000));
  CHECK_FALSE(m.local().posesCover(200'000'000));
}

TEST_CASE("pipeline: the sensor mount from a calibration tilts the beam down", "[unit][pipeline]") {
  LaserCalibration cal;
  cal.mount_tilt_down_rad = 0.2;
  cal.mount_offset_m = {0.5, 0, 0.3};
  const Pose m = sensorMount(cal);
  const Vec3 beam = m.orientation * Vec3(1, 0, 0);
  CHECK(beam.z() == Approx(std::sin(0.2)));  // z is down
  CHECK(m.position.x() == Approx(0.5));
  RangefinderModel model;
  model.cal = cal;
  RangefinderSim sim(model, World{});
  CHECK(sim.mountPose().orientation.isApprox(m.orientation));
}

TEST_CASE("pipeline: pose uncertainty, a DEGRADED or uncertain pose is weighted down, skipped or ignored as configured",
          "[unit][pipeline]") {
  LocalStageOptions ls;
  ls.local_map.dims = {40, 40, 8};
  ls.local_map.cell_size_m = 0.5;
  ls.local_map.desired_offset_m = Vec3(10, 10, 2);
  // one lone beam per case: its end point counts at once, and its passes as whole misses
  ls.local_map.clamped.confirm_s = 0;
  ls.local_map.clamped.near_weight = 1;
  const Pose mount{};
  SensorLimits lim;
  const Vec3 wall(5.25, 0.25, -2.75);  // the cell the beam ends in (5 m north of the sensor)
  // one beam north, ending 5 m away, from a pose with the given sigma and flag, in one batch
  auto run = [&](PoseUncertainty rule, double sigma, bool degraded, int batches, BatchCounts* last = nullptr) {
    ls.pose_uncertainty = rule;
    LocalPipeline p(ls);
    for (int k = 0; k <= 100; ++k)
      p.pushPose({k * 10'000'000LL, {Vec3(0.01, 0.01, -2.99), Quat::Identity()}}, sigma, degraded);
    for (int b = 0; b < batches; ++b) {
      TimedSample s;
      s.stamp_ns = 100'000'000 + b * 2'000'000;
      s.range_m = 5.2;
      const auto c = p.integrate(std::vector{s}, mount, lim, {}, {});
      if (last) *last = c;
    }
    return p.map().valueAt(wall).value_or(0);  // (never placed: nothing integrated)
  };
  const ClampedParams cp;
  BatchCounts c;
  // certain poses: full weight
  CHECK(run(PoseUncertainty::kWeight, 0.05, false, 1, &c) == cp.hit);
  CHECK(c.weight == 1);
  // sigma 0.5 m at 0.5 m cells: weight (0.5 / 1.0)^2 = 1/4, and no new obstacle from it
  CHECK(run(PoseUncertainty::kWeight, 0.5, true, 3, &c) == 0);
  CHECK(c.weight == Approx(0.25));
  CHECK(c.of(SampleResult::kHit) == 1);
  // the free cells before it are cleared, at a quarter of the weight
  {
    ls.pose_uncertainty = PoseUncertainty::kWeight;
    LocalPipeline p(ls);
    for (int k = 0; k <= 100; ++k) p.pushPose({k * 10'000'000LL, {Vec3(0.01, 0.01, -2.99), Quat::Identity()}}, 0.5);
    TimedSample s;
    s.stamp_ns = 500'000'000;
    s.range_m = 5.2;
    p.integrate(std::vector{s}, mount, lim, {}, {});
    CHECK(*p.map().valueAt(Vec3(2.25, 0.25, -2.75)) == static_cast<int32_t>(std::lround(cp.miss * 0.25)));
  }
  // beyond max_position_sigma_m: not integrated at all
  CHECK(run(PoseUncertainty::kWeight, 3.0, true, 1, &c) == 0);
  CHECK(c.uncertain_pose == 1);
  CHECK(c.of(SampleResult::kHit) == 0);
  // a sigma that is not a number, or a DEGRADED pose with no sigma: no certainty, not integrated
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity(), -1.0}) {
    CHECK(run(PoseUncertainty::kWeight, bad, false, 1, &c) == 0);
    CHECK(c.uncertain_pose == 1);
  }
  CHECK(run(PoseUncertainty::kWeight, 0.0, true, 1, &c) == 0);
  CHECK(c.uncertain_pose == 1);
  CHECK(run(PoseUncertainty::kWeight, 0.0, false, 1) ==
        cp.hit);  // no sigma, not degraded: certain
                  // skip_degraded looks at the flag only; ignore integrates everything at full weight
  CHECK(run(PoseUncertainty::kSkipDegraded, 0.05, true, 1, &c) == 0);
  CHECK(c.uncertain_pose == 1);
  CHECK(run(PoseUncertainty::kSkipDegraded, 3.0, false, 1) == cp.hit);
  CHECK(run(PoseUncertainty::kIgnore, 3.0, true, 1) == cp.hit);
  // a dropout that starts after a sample's stamp leaves the sample its full weight
  {
    ls.pose_uncertainty = PoseUncertainty::kWeight;
    LocalPipeline p(ls);
    for (int k = 0; k <= 100; ++k)
      p.pushPose({k * 10'000'000LL, {Vec3(0.01, 0.01, -2.99), Quat::Identity()}}, k < 60 ? 0.0 : 0.5, k >= 60);
    TimedSample s;
    s.range_m = 5.2;
    s.stamp_ns = 300'000'000;  // between certain poses
    CHECK(p.integrate(std::vector{s}, mount, lim, {}, {}).weight == 1);
    s.stamp_ns = 595'000'000;  // between the last certain pose and the first uncertain one
    CHECK(p.integrate(std::vector{s}, mount, lim, {}, {}).weight == Approx(0.25));
    s.stamp_ns = 800'000'000;
    CHECK(p.integrate(std::vector{s}, mount, lim, {}, {}).weight == Approx(0.25));
  }
}

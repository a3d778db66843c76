#include "helimap/config/core_options.hpp"

#include <catch2/catch.hpp>

#include <cstdio>
#include <fstream>

using namespace helimap;

namespace {
std::string writeTemp(const std::string& name, const std::string& text) {
  const std::string p = "/tmp/helimap_test_" + name;
  std::ofstream(p) << text;
  return p;
}
}  // namespace

TEST_CASE("config: a value is loaded, unknown key, wrong type and out-of-range name file and key", "[unit][config]") {
  core::LocalMapOptions o;
  auto d = [&](config::Schema& s) { s.section("local_map", [&](config::Schema& l) { config::describe(l, o); }); };
  config::loadString("local_map: {cell_size_m: 0.25, traversal: bresenham}", "a.yaml", d);
  CHECK(o.cell_size_m == 0.25);
  CHECK(o.traversal == core::Traversal::kBresenham);
  CHECK_THROWS_WITH(
      config::loadString("local_map: {cel_size_m: 1}", "a.yaml", d),
      Catch::Contains("a.yaml") && Catch::Contains("local_map.cel_size_m") && Catch::Contains("unknown key"));
  CHECK_THROWS_WITH(
      config::loadString("local_map: {cell_size_m: big}", "b.yaml", d),
      Catch::Contains("b.yaml") && Catch::Contains("local_map.cell_size_m") && Catch::Contains("a number"));
  CHECK_THROWS_WITH(config::loadString("local_map: {cell_size_m: -1}", "c.yaml", d),
                    Catch::Contains("c.yaml") && Catch::Contains("cell_size_m") && Catch::Contains("in ["));
  CHECK_THROWS_WITH(config::loadString("local_map: {traversal: dda}", "d.yaml", d),
                    Catch::Contains("exact | bresenham"));
  CHECK_THROWS_WITH(config::loadString("local_map: [1, 2]", "e.yaml", d), Catch::Contains("expected a map"));
  CHECK_THROWS_WITH(config::loadString("{{{", "f.yaml", d), Catch::Contains("not valid YAML"));
  // --set overrides
  const std::string p = writeTemp("over.yaml", "local_map: {cell_size_m: 0.5}\n");
  config::loadFileWithOverrides(p, {"local_map.cell_size_m=2", "local_map.dims=[4, 4, 2]"}, d);
  CHECK(o.cell_size_m == 2);
  CHECK(o.dims == core::Idx3{4, 4, 2});
  CHECK_THROWS_AS(config::loadFile("/nonexistent/x.yaml", d), config::ConfigError);
}

TEST_CASE("config: --print-config lists every option with its default", "[unit][config]") {
  core::KdTreeOptions o;
  const std::string text = config::dump([&](config::Schema& s) { config::describe(s, o); });
  CHECK_THAT(text, Catch::Contains("min_cell_size_m: 0.5") && Catch::Contains("merge_tolerance: 0"));
}

TEST_CASE("config: the repository's config files load", "[unit][config]") {
  const std::string root = HELIMAP_SOURCE_DIR;
  const auto cal = config::loadCalibration(root + "/config/laser_calib.yaml");
  CHECK(cal.samples_per_sweep == 250);
  const auto w = config::loadWorld(root + "/config/worlds/urban.yaml");
  CHECK(w.buildings.size() >= 8);
  for (int v = 1; v <= 3; ++v) {
    const auto f = config::loadFlightPlan(root + "/config/flights/heli" + std::to_string(v) + ".yaml");
    CHECK(f.plan.steps.size() >= 3);
  }
}

TEST_CASE("config: calibration ignores *_deg and generated:, rejects other unknown keys", "[unit][config]") {
  std::vector<std::string> warn;
  const auto p = writeTemp("cal.yaml", "angle0_rad: -1.4\nangle0_deg: -80\ngenerated: {by: tool}\n");
  const auto c = config::loadCalibration(p, &warn);
  CHECK(c.angle0_rad == -1.4);
  CHECK(warn.size() == 1);
  const auto q = writeTemp("cal2.yaml", "angle0_rad: -1.4\nbogus: 3\n");
  CHECK_THROWS_WITH(config::loadCalibration(q), Catch::Contains("bogus"));
  const auto r = writeTemp("cal3.yaml", "range_res_m: 0\n");
  CHECK_THROWS_WITH(config::loadCalibration(r), Catch::Contains("range_res_m"));
}

TEST_CASE("config: world and flight files report the bad entry", "[unit][config]") {
  const auto w =
      writeTemp("w.yaml", "ground: {down: 0}\nbuildings:\n  - {name: a, center: [1, 2], size: [1, 2, -3]}\n");
  CHECK_THROWS_WITH(config::loadWorld(w), Catch::Contains("buildings[0].size"));
  const auto f = writeTemp("f.yaml", "start: [0, 0, 0]\nsteps:\n  - {takeoff: {altitude_m: 10}}\n  - {warp: {}}\n");
  CHECK_THROWS_WITH(config::loadFlightPlan(f), Catch::Contains("steps[1]") && Catch::Contains("unknown step"));
}

TEST_CASE("config/thesis.yaml holds the thesis parameters in metres", "[unit][config][thesis]") {
  const std::string root = HELIMAP_SOURCE_DIR;
  core::LocalMapOptions lm;
  int update_rate = 0, tol = -1;
  bool evicted = true;
  config::loadFileWithOverrides(
      root + "/config/thesis.yaml", {},
      [&](config::Schema& s) {
        s.section("local_map", [&](config::Schema& l) { config::describe(l, lm); });
        s.field("update_rate", update_rate, "");
        s.field("conglomerate_tolerance", tol, "");
        s.field("publish_evicted", evicted, "");
        s.ignore("snapshot_changed_only");
      },
      nullptr, "local_mapper");
  const double ft = 0.3048;
  CHECK(lm.dims == core::Idx3{30, 30, 3});
  CHECK(lm.cell_size_m == Approx(4 * ft));
  CHECK(lm.desired_offset_m.x() == Approx(58 * ft));
  CHECK(lm.desired_offset_m.z() == Approx(6 * ft));
  CHECK(lm.max_deviation_m == Approx(6 * ft));
  CHECK(lm.traversal == core::Traversal::kBresenham);
  CHECK(lm.rule == core::UpdateRule::kThesis);
  CHECK(lm.hit_points == 3);
  CHECK(lm.miss_points == -1);
  CHECK(lm.thesis_compat);
  CHECK(update_rate == 4);
  core::KdTreeOptions kt;
  double delta_period = 0;
  config::loadFileWithOverrides(
      root + "/config/thesis.yaml", {},
      [&](config::Schema& s) {
        s.section("tree", [&](config::Schema& t) { config::describe(t, kt); });
        s.ignore("conglomerate_every").ignore("apply_evicted");
        s.field("delta_period_s", delta_period, "");
      },
      nullptr, "global_mapper");
  CHECK(delta_period == 1.0);  // the shared map once per second
  double batch_rate = 0;
  config::loadFileWithOverrides(
      root + "/config/thesis.yaml", {},
      [&](config::Schema& s) {
        s.field("batch_rate_hz", batch_rate, "");
        s.ignore("source").ignore("protocol").ignore("calibration").ignore("filter");
      },
      nullptr, "scanner_driver");
  CHECK(batch_rate == 20.0);  // 25 samples per update at 500 Hz
  CHECK(kt.initial_box.lo.x() == Approx(-300 * ft));
  CHECK(kt.initial_box.hi.z() == Approx(5 * ft));
  CHECK(kt.initial_box.lo.z() == Approx(-60 * ft));
  CHECK(kt.min_cell_size_m == Approx(5 * ft));
  CHECK(kt.merge_tolerance == 3);
  CHECK(kt.add_mode == core::AddMode::kAdd);
}

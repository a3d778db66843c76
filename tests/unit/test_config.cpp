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
  core::BeamRotation rotation = core::BeamRotation::kBody;
  core::WindowCells cells = core::WindowCells::kBoxes;
  core::PoseUncertainty pose_rule = core::PoseUncertainty::kWeight;
  double max_sigma = 0;
  config::loadFileWithOverrides(
      root + "/config/thesis.yaml", {},
      [&](config::Schema& s) {
        s.section("local_map", [&](config::Schema& l) { config::describe(l, lm); });
        s.field("update_rate", update_rate, "");
        s.field("conglomerate_tolerance", tol, "");
        s.field("publish_evicted", evicted, "");
        s.ignore("snapshot_changed_only");
        s.choice("beam_rotation", rotation, "",
                 {{"body", core::BeamRotation::kBody}, {"thesis", core::BeamRotation::kThesis}});
        s.choice("window_cells", cells, "",
                 {{"boxes", core::WindowCells::kBoxes}, {"every_cell", core::WindowCells::kEveryCell}});
        config::describePoseUncertainty(s, pose_rule, max_sigma);
      },
      nullptr, "local_mapper");
  CHECK(rotation == core::BeamRotation::kThesis);      // appendix C.9's order
  CHECK(cells == core::WindowCells::kEveryCell);       // C.16: every cell on its own
  CHECK(pose_rule == core::PoseUncertainty::kIgnore);  // the nav estimate taken as exact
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
  CHECK(kt.cover_test == core::CoverTest::kThesisX1);
  CHECK(kt.split_children == core::SplitChildren::kInitValue);
  CHECK(kt.outside == core::OutsideBoxes::kMarkBorder);
  CHECK_FALSE(kt.grow);
}

// Regression cases of the parser fuzzing (docs/reliability.md): each aborted a process or was
// accepted silently before.
TEST_CASE("config: a key that is a list or a map, a key twice, a directory or a FIFO are refused by name",
          "[unit][config]") {
  core::LocalMapOptions o;
  auto d = [&](config::Schema& s) { s.section("local_map", [&](config::Schema& l) { config::describe(l, o); }); };
  CHECK_THROWS_WITH(config::loadString("? [a, b]\n: 1\n", "k.yaml", d),
                    Catch::Contains("k.yaml") && Catch::Contains("a key must be a plain word, not a list"));
  CHECK_THROWS_WITH(config::loadString("local_map:\n  ? {a: 1}\n  : 2\n", "k.yaml", d),
                    Catch::Contains("local_map.?") && Catch::Contains("not a map"));
  CHECK_THROWS_WITH(config::loadString("local_map: {cell_size_m: 1, cell_size_m: 2}", "dup.yaml", d),
                    Catch::Contains("local_map.cell_size_m") && Catch::Contains("appears twice"));
  CHECK_THROWS_WITH(config::loadString("a: [{x: 1, x: 2}]", "dup.yaml", d), Catch::Contains("a[0].x"));
  CHECK_THROWS_WITH(config::loadFile("/tmp", d), Catch::Contains("/tmp: is a directory"));
  CHECK_THROWS_WITH(config::loadFile("/dev/null", d), Catch::Contains("not a regular file"));
  CHECK_THROWS_WITH(config::loadFile("/tmp/helimap_no_such_config.yaml", d), Catch::Contains("no such file"));
  CHECK_THROWS_WITH(config::loadString(std::string(200, '[') + std::string(200, ']'), "deep.yaml", d),
                    Catch::Contains("deep.yaml"));
  CHECK_THROWS_WITH(config::loadFileWithOverrides("", {"local_map.? [a]=1"}, d), Catch::Contains("--set"));
  // the calibration and the flight plan walk YAML themselves: the same checks
  const std::string cal = writeTemp("cal_key.yaml", "angle0_rad: 0\n? [a, b]\n: 1\n");
  CHECK_THROWS_WITH(config::loadCalibration(cal), Catch::Contains("a key must be a plain word"));
  const std::string fl = writeTemp("flight_key.yaml", "start: [0, 0, 0]\nsteps:\n  - ? [x]\n    : 1\n");
  CHECK_THROWS_WITH(config::loadFlightPlan(fl), Catch::Contains("a key must be a plain word"));
  const std::string w =
      writeTemp("world_name.yaml", "buildings:\n  - {name: {a: 1}, center: [0, 0], size: [1, 1, 1]}\n");
  CHECK_THROWS_WITH(config::loadWorld(w), Catch::Contains("buildings[0].name") && Catch::Contains("a string"));
}

TEST_CASE("config: flight plans are bounded (hover, orbit turns and radius, positions, steps that are not maps)",
          "[unit][config]") {
  auto plan = [](const std::string& step) {
    return writeTemp("flight_b.yaml", "start: [0, 0, 0]\nsteps:\n  - {takeoff: {altitude_m: 10}}\n  - " + step + "\n");
  };
  CHECK_NOTHROW(config::loadFlightPlan(plan("{hover: {duration_s: 5}}")));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{hover: {duration_s: 1e300}}")), Catch::Contains("duration_s"));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{orbit: {center: [0, 0], radius_m: 10, turns: 1e6}}")),
                    Catch::Contains("turns in (0, 1000]"));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{orbit: {center: [0, 0], radius_m: 1e9}}")),
                    Catch::Contains("radius_m"));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{waypoint: {ned: [1e12, 0, -10]}}")), Catch::Contains("1000 km"));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{hover: 5}")),
                    Catch::Contains("steps[1].hover") && Catch::Contains("expected a map"));
  CHECK_THROWS_WITH(config::loadFlightPlan(plan("{orbit: {center: [0, 0], radius_m: 5, clockwise: maybe}}")),
                    Catch::Contains("clockwise") && Catch::Contains("true or false"));
}

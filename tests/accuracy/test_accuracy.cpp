// Accuracy: simulated missions over two different worlds, replayed through
// the code that flies (driver parsing, per-sample poses, local and global
// map) and scored against the worlds by replay::GroundTruth; OctoMap
// (insertRay) gets the same samples at the same resolution in the same run.
#include "helimap/config/core_options.hpp"
#include "helimap/replay/accuracy.hpp"
#include "helimap/replay/capture.hpp"
#include "helimap/replay/replay.hpp"

#include <catch2/catch.hpp>

#include <fstream>
#include <iostream>
#include <sstream>

using namespace helimap;
using namespace helimap::core;

namespace {
struct Mission {
  const char* world;
  const char* flight;
};

replay::Comparison scoreMission(const Mission& m, double range_sigma_m, double res,
                                const replay::Options& opt = replay::Options{}) {
  const std::string src = HELIMAP_SOURCE_DIR;
  const World world = config::loadWorld(src + "/config/worlds/" + m.world);
  const auto flight = config::loadFlightPlan(src + "/config/flights/" + m.flight);
  RangefinderModel model;
  model.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  model.spurious_prob = 0.01;
  model.range_sigma_m = range_sigma_m;
  model.max_range_m = model.cal.max_range_m;
  const auto cap = replay::simulateCapture(flight.plan, flight.noise, world, model, false);
  auto c = replay::compare(opt, cap, world, model.cal, model.max_range_m, res);
  REQUIRE(c.replay.lines == cap.samples.size());
  auto line = [](const char* who, const replay::AccuracyScore& s) {
    std::cout << "  " << who << ": precision " << s.precision << " recall " << s.recall << " F1 " << s.f1 << " ghosts "
              << s.ghosts << " misses " << s.misses << " hit-cell recall " << s.hit_recall << "\n";
  };
  std::cout << m.world << " + " << m.flight << ", range sigma " << range_sigma_m << " m, " << res << " m, "
            << c.helimap.crossed << " crossed cells:\n";
  line("helimap", c.helimap);
  line("octomap", c.octomap);
  return c;
}
}  // namespace

TEST_CASE("accuracy: two worlds at 0.5 m, precision >= 0.98, ghosts <= OctoMap's, recall >= OctoMap's + 0.05",
          "[accuracy][slow]") {
  const Mission m = GENERATE(Mission{"urban.yaml", "survey-150.yaml"}, Mission{"suburb.yaml", "suburb-tour.yaml"});
  const auto c = scoreMission(m, 0.05, 0.5);
  CHECK(c.helimap.precision >= 0.98);
  CHECK(c.helimap.ghosts <= c.octomap.ghosts);
  CHECK(c.helimap.recall >= c.octomap.recall + 0.05);
  CHECK(c.helimap.tp > 300);
}

TEST_CASE("accuracy: with 0.5 m range noise helimap's F1 is at least OctoMap's on both worlds", "[accuracy][slow]") {
  const Mission m = GENERATE(Mission{"urban.yaml", "survey-150.yaml"}, Mission{"suburb.yaml", "suburb-tour.yaml"});
  const auto c = scoreMission(m, 0.5, 0.5);
  CHECK(c.helimap.f1 >= c.octomap.f1);
  CHECK(c.helimap.tp > 200);
}

TEST_CASE("accuracy: a 20 s GPS dropout with drift: weighting the uncertain poses keeps the ghosts out",
          "[accuracy][slow]") {
  const Mission m{"urban.yaml", "survey-150-dropout.yaml"};
  replay::Options ignore, skip, weight;
  ignore.pose_uncertainty = PoseUncertainty::kIgnore;
  skip.pose_uncertainty = PoseUncertainty::kSkipDegraded;
  weight.pose_uncertainty = PoseUncertainty::kWeight;
  std::cout << "pose_uncertainty ignore:\n";
  const auto a = scoreMission(m, 0.05, 0.5, ignore);
  std::cout << "pose_uncertainty skip_degraded:\n";
  const auto b = scoreMission(m, 0.05, 0.5, skip);
  std::cout << "pose_uncertainty weight:\n";
  const auto c = scoreMission(m, 0.05, 0.5, weight);
  CHECK(a.replay.weighted == 0);
  CHECK(b.replay.uncertain_pose > 9000);  // ~20 s x 500 Hz skipped
  CHECK(c.replay.weighted > 5000);        // weighted down, not skipped, while sigma < max_position_sigma_m
  // the drifted poses put walls where there are none...
  CHECK(a.helimap.precision < 0.95);
  CHECK(a.helimap.ghosts > 5 * c.helimap.ghosts);
  // ...which the rules keep out, with the precision of a flight without the dropout
  for (const auto* x : {&b, &c}) {
    CHECK(x->helimap.precision >= 0.98);
    CHECK(x->helimap.ghosts <= x->octomap.ghosts / 5);
    CHECK(x->helimap.tp > 500);
  }
}

TEST_CASE("replay: a corrupt line, a nav gap, a missing file are reported and never crash it", "[accuracy][replay]") {
  const std::string src = HELIMAP_SOURCE_DIR;
  const World world = config::loadWorld(src + "/config/worlds/urban.yaml");
  const auto flight = config::loadFlightPlan(src + "/config/flights/heli1.yaml");
  RangefinderModel model;
  model.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  auto cap = replay::simulateCapture(flight.plan, flight.noise, world, model, false);
  // damage: garbage lines in the capture, a 2 s hole and a NaN row in the nav log
  for (size_t at : {cap.laser.size() / 10, cap.laser.size() / 2, cap.laser.size() * 9 / 10})
    cap.laser.replace(at, 5, "Zq#@!");
  std::string nav;
  std::istringstream in(cap.nav_csv);
  size_t line = 0, dropped = 0;
  for (std::string l; std::getline(in, l); ++line) {
    if (line > 1000 && line <= 1200) {
      ++dropped;
      continue;  // t in (10 s, 12 s]: a nav gap
    }
    nav += (line == 2000 ? std::string("20.0,nan,0,0,0,0,0") : l) + "\n";
  }
  const std::string navp = "/tmp/helimap_acc_badnav.csv", laserp = "/tmp/helimap_acc_badlaser.txt";
  std::ofstream(navp) << nav;
  std::ofstream(laserp, std::ios::binary) << cap.laser;
  replay::Options opt;
  KdTree tree(opt.tree);
  const auto s = replay::run(opt, navp, laserp, model.cal, tree);
  CHECK(s.nav_rejected == 1);  // the NaN row, with its line number
  CHECK_THAT(s.nav_errors.at(0),
             Catch::Contains(":1801:"));  // input line 2000, after the 200 dropped rows, plus the header
  CHECK(s.rejected.count("bad_line"));    // the garbage lines
  CHECK(s.no_pose > 400);                 // ~2 s x 500 Hz minus the interpolable edges
  CHECK(s.hits > 1000);
  CHECK_THROWS_WITH(replay::run(opt, "/nonexistent/nav.csv", laserp, model.cal, tree),
                    Catch::Contains("/nonexistent/nav.csv"));
  CHECK_THROWS_WITH(replay::run(opt, navp, "/nonexistent/laser.txt", model.cal, tree), Catch::Contains("laser.txt"));
}

// Accuracy: simulated missions over two different worlds, replayed through
// the code that flies (driver parsing, per-sample poses, local and global
// map) and scored against the worlds by replay::GroundTruth; OctoMap
// (insertRay) gets the same samples at the same resolution in the same run.
#include "helimap/config/core_options.hpp"
#include "helimap/core/shared_map.hpp"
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
  // no more free space carved through walls into buildings than OctoMap (the batch rule had 5x its)
  std::cout << "  free inside buildings: helimap " << c.helimap_free_inside_m3 << " m^3, octomap "
            << c.octomap_free_inside_m3 << " m^3\n";
  CHECK(c.helimap_free_inside_m3 <= c.octomap_free_inside_m3);
  CHECK(c.octomap_free_inside_m3 > 0);
}

// At 0.25 m the targets (precision 0.98, recall OctoMap's + 0.05) are reached on the
// suburb and not on the urban block (docs/accuracy.md); what holds is asserted so that it keeps
// holding: fewer ghosts than OctoMap, precision and recall above its, no ghost far from a
// surface (the end-point confirmation's doing), and the targets on the suburb.
TEST_CASE("accuracy: two worlds at 0.25 m, ghosts below OctoMap's, precision and recall above its, no far ghost",
          "[accuracy][slow]") {
  const Mission m = GENERATE(Mission{"urban.yaml", "survey-150.yaml"}, Mission{"suburb.yaml", "suburb-tour.yaml"});
  const auto c = scoreMission(m, 0.05, 0.25);
  CHECK(c.helimap.ghosts < c.octomap.ghosts);
  CHECK(c.helimap.precision > c.octomap.precision);
  CHECK(c.helimap.recall > c.octomap.recall);
  CHECK(c.helimap.ghosts_far == 0);
  CHECK(c.octomap.ghosts_far > 10);  // the spurious returns are there to be confirmed away
  CHECK(c.helimap.tp > 800);
  if (std::string(m.world) == "suburb.yaml") {  // met there; on the urban block precision and recall fall short
    CHECK(c.helimap.precision >= 0.98);
    CHECK(c.helimap.recall >= c.octomap.recall + 0.05);
  }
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

namespace {
// A flight through a world, replayed: the vehicle's global map.
KdTree flyAndMap(const World& world, const std::string& flight_file) {
  const std::string src = HELIMAP_SOURCE_DIR;
  const auto flight = config::loadFlightPlan(src + "/tests/data/" + flight_file);
  RangefinderModel model;
  model.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  model.max_range_m = model.cal.max_range_m;
  const auto cap = replay::simulateCapture(flight.plan, flight.noise, world, model, false);
  replay::Options opt;
  KdTree tree(opt.tree);
  std::istringstream laser(cap.laser);
  const auto sum = replay::run(opt, cap.nav_csv, flight_file, laser, model.cal, tree);
  REQUIRE(sum.hits > 1000);
  return tree;
}
// The 0.5 m cells touching a box of the world: how many a predicate holds for.
size_t cellsOf(const Building& b, const std::function<bool(const Vec3&)>& pred) {
  World only;  // the box alone on the ground (the ground's own cells, z in [-0.5, 0], are left out)
  only.buildings = {b};
  only.buildings[0].present_from_s = -1e300;
  only.buildings[0].present_until_s = 1e300;
  size_t n = 0;
  for (double x = b.center_n - 4; x < b.center_n + 4; x += 0.5)
    for (double y = b.center_e - 4; y < b.center_e + 4; y += 0.5)
      for (double z = -b.height - 1; z < -0.5; z += 0.5) {
        const Box c{Vec3(std::floor(x * 2) / 2, std::floor(y * 2) / 2, std::floor(z * 2) / 2),
                    Vec3(std::floor(x * 2) / 2 + 0.5, std::floor(y * 2) / 2 + 0.5, std::floor(z * 2) / 2 + 0.5)};
        if (only.touches(c) && pred(c.center())) ++n;
      }
  return n;
}
std::vector<DeltaLeaf> fullDelta(const KdTree& t) {
  std::vector<DeltaLeaf> out;
  t.forEachLeaf([&](const Leaf& l) {
    if (l.value != 0) out.push_back({l.box, l.value});
  });
  return out;
}
}  // namespace

TEST_CASE(
    "accuracy: a van drives off: cleared from the map of the vehicle that sees it go, and from the shared map "
    "by another vehicle seeing through its place",
    "[accuracy][slow]") {
  const std::string src = HELIMAP_SOURCE_DIR;
  const World world = config::loadWorld(src + "/tests/data/van-world.yaml");
  const Building& van = world.buildings.at(0);
  const Building& shed = world.buildings.at(1);
  REQUIRE(van.name == "van");
  auto occupied = [](const KdTree& t) {
    return [p = &t](const Vec3& c) {
      const auto l = p->leafAt(c);
      return l && l->value > 0;
    };
  };
  const KdTree h1 = flyAndMap(world, "van-heli1.yaml");           // saw the van, left before it went
  const KdTree stays = flyAndMap(world, "van-heli1-stays.yaml");  // saw it go
  const KdTree h2 = flyAndMap(world, "van-heli2.yaml");           // came after it had gone
  const size_t van_h1 = cellsOf(van, occupied(h1)), van_stays = cellsOf(van, occupied(stays)),
               van_h2 = cellsOf(van, occupied(h2));
  // the van's cells heli1 mapped occupied and heli2 saw through with confidence
  auto confidentlyFree = [](const KdTree& t) {
    return [p = &t](const Vec3& c) {
      const auto l = p->leafAt(c);
      return l && l->value <= -810;
    };
  };
  auto both = [](auto a, auto b) { return [a, b](const Vec3& c) { return a(c) && b(c); }; };
  const size_t seen_through = cellsOf(van, both(occupied(h1), confidentlyFree(h2)));
  std::cout << "van cells occupied: heli1 " << van_h1 << ", heli1 staying " << van_stays << ", heli2 " << van_h2
            << "; occupied for heli1 and seen through by heli2: " << seen_through << "\n";
  CHECK(van_h1 > 15);
  CHECK(van_stays <= van_h1 / 10);  // the vehicle map forgets what it saw leave (where its scan plane crossed again)
  CHECK(van_h2 == 0);
  CHECK(seen_through >= van_h1 / 2);  // heli2 saw through most of where the van was
  const size_t shed_both = cellsOf(shed, both(occupied(h1), occupied(h2)));
  CHECK(shed_both > 10);
  for (MergeRule rule : {MergeRule::kSum, MergeRule::kForgetContradicted}) {
    KdTreeOptions so = h1.options();
    so.merge_tolerance = 0;  // as config/map_merger.yaml: the shared tree is exact
    SharedMap m(so, so);
    m.setRule(rule, 810);
    REQUIRE(m.apply(1, 0, 1, fullDelta(h1)) == DeltaResult::kApplied);
    REQUIRE(m.apply(2, 0, 1, fullDelta(h2)) == DeltaResult::kApplied);
    const KdTree& s = m.shared();
    const size_t kept = cellsOf(van, both(both(occupied(h1), confidentlyFree(h2)), occupied(s)));
    const size_t shed_kept = cellsOf(shed, both(both(occupied(h1), occupied(h2)), occupied(s)));
    std::cout << (rule == MergeRule::kSum ? "sum" : "forget_contradicted") << ": of those, occupied in the shared map "
              << kept << "; shed cells both mapped, occupied in the shared map " << shed_kept << " of " << shed_both
              << "; forgotten " << m.forgottenVolume() << " m^3\n";
    CHECK(s.sameFunction(m.expected()));
    CHECK(shed_kept == shed_both);  // where they agree the evidence adds, under either rule
    if (rule == MergeRule::kSum)
      CHECK(kept >= seen_through / 2);  // the plain sum keeps heli1's van: heli2's free evidence cannot outweigh it
    else
      CHECK(kept == 0);  // removed evidence does not stay in the sum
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

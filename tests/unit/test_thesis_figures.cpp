// The thesis' §8.2 results and Figures 8-3, 8-5 to 8-11 on helimap's pipeline
// in thesis mode (config/thesis.yaml, read through the components' own option
// descriptions), each checked for what the thesis says it shows.
// helimap-thesis prints the same runs (docs/thesis-reproduction.md).
#include "thesis_setup.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <string>

using namespace helimap;

namespace {
const std::string kSrc = HELIMAP_SOURCE_DIR;

replay::ThesisScene scene() {
  return thesis::thesisScene(kSrc);
}

replay::SimulatedMission thesisMission(const replay::ThesisScene& sc, const std::vector<std::string>& local_over = {},
                                       const std::vector<std::string>& global_over = {}) {
  return thesis::thesisMission(kSrc, sc, local_over, global_over);
}

bool has(const std::vector<std::string>& v, const std::string& x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}
}  // namespace

TEST_CASE(
    "§8.2.2: at the thesis' parameters the global map holds about the thesis' thousand cells, and 1 Hz updates "
    "change little",
    "[unit][thesis][figures]") {
  const auto sc = scene();
  const core::Vec3 mid = sc.flightCentre();
  const double ft = 0.3048;
  const std::vector<std::string> s822{"tree.initial_box_lo_m=[" + std::to_string(mid.x() - 150 * ft) + ", " +
                                          std::to_string(mid.y() - 150 * ft) + ", " +
                                          std::to_string(5 * ft - 100 * ft) + "]",
                                      "tree.initial_box_hi_m=[" + std::to_string(mid.x() + 150 * ft) + ", " +
                                          std::to_string(mid.y() + 150 * ft) + ", " + std::to_string(5 * ft) + "]",
                                      "tree.min_cell_size_m=3.048", "tree.merge_tolerance=10"};
  const auto at5 = replay::runThesisTableRow("5 Hz", thesisMission(sc, {}, s822), sc);
  const auto at1 = replay::runThesisTableRow("1 Hz", thesisMission(sc, {"update_rate=20"}, s822), sc);
  INFO("5 Hz: " << at5.nodes << " nodes, " << at5.leaves << " leaves; 1 Hz: " << at1.nodes << " nodes");
  // "nearly 1000 cells": the same order of magnitude, whichever of nodes or leaves the thesis counted
  CHECK(at5.nodes > 300);
  CHECK(at5.nodes < 3000);
  CHECK(at5.sum.mission_s > 100);  // a 2-3 minute mission
  CHECK(at5.sum.mission_s < 180);
  // 1 Hz: a fifth of the updates, and the same map where it counts
  CHECK(at1.sum.windows * 5 == Approx(double(at5.sum.windows)).epsilon(0.02));
  const auto g = replay::compareClasses(*at5.tree, *at1.tree, at5.tree->options().initial_box, 1.0);
  CHECK(g.cells > 10000);
  CHECK(double(g.same) / g.cells > 0.95);
  CHECK(double(g.occupied_both) / g.occupied_a > 0.9);
}

TEST_CASE("Figures 8-5 to 8-11: the thesis-mode maps at the moments of §8.2.3 show what the thesis says they show",
          "[unit][thesis][figures]") {
  const auto sc = scene();
  const auto m = thesisMission(sc);
  const auto figs = replay::runThesisFigures(m, sc);
  REQUIRE(figs.size() == 7);
  const double cell = m.local.local_map.cell_size_m;
  for (const auto& f : figs) {
    INFO("Figure " << f.id << " at " << f.t_s << " s: local " << f.local_known << "/" << f.local_occupied << ", global "
                   << f.global_occupied);
    // the local map is 3 cells high (by its dims) and keeps the sensor inside as it climbs and descends
    CHECK(f.sensor.z() > f.local_z_lo);
    CHECK(f.sensor.z() < f.local_z_hi);
  }
  const auto& f85 = figs[0];
  const auto& f86 = figs[1];
  const auto& f87 = figs[2];
  const auto& f88 = figs[3];
  const auto& f89 = figs[4];
  const auto& f810 = figs[5];
  const auto& f811 = figs[6];
  // 8-5: one sweep's worth of samples in both maps, on the ground
  CHECK(f85.t_s < 1.0);
  CHECK(f85.local_known > 50);
  CHECK(f85.global_occupied > 0);
  CHECK(f85.sensor.z() > -2);
  // 8-6: hovering at 30 ft in front of the first building; the local map only at that height, the
  // global map with the whole history: the wall below it too, seen during the take-off
  CHECK(f86.sensor.z() < -8.5);
  CHECK(has(f86.local_sees, "office_a"));
  CHECK(has(f86.global_sees, "office_a"));
  CHECK(has(f86.global_sees_below, "office_a"));  // its wall below the local window, from the climb
  CHECK(f86.global_occupied_z_hi - f86.global_occupied_z_lo > 3 * cell);
  // 8-7: east of the first building, which the local map holds
  CHECK(f87.sensor.y() > -6);  // office_a's east face is at about y = -8.9
  CHECK(has(f87.local_sees, "office_a"));
  // 8-8: between the two buildings: both in the local map
  CHECK(has(f88.local_sees, "office_a"));
  CHECK((has(f88.local_sees, "court_west") || has(f88.local_sees, "court_east")));
  // 8-9: in the courtyard: its three wings in both maps
  for (const char* wing : {"court_west", "court_east", "court_south"}) {
    CHECK(has(f89.local_sees, wing));
    CHECK(has(f89.global_sees, wing));
  }
  // 8-10: round the first building: the global map holds everything seen so far
  CHECK(f810.t_s > f89.t_s + 30);
  CHECK(has(f810.global_sees, "office_a"));
  CHECK(has(f810.global_sees, "court_south"));
  CHECK(f810.global_occupied >= f89.global_occupied);
  // 8-11: landed: no obstacles in the local map, the global map keeps the mission's history
  CHECK(f811.sensor.z() > -2);
  CHECK(f811.local_occupied == 0);
  CHECK(f811.global_occupied * 10 >= f810.global_occupied * 9);
  CHECK(has(f811.global_sees, "office_a"));
  CHECK(has(f811.global_sees, "court_west"));
}

TEST_CASE("Figure 8-3: with range errors of sigma 10 ft the maps still hold the wall, smeared",
          "[unit][thesis][figures]") {
  const auto sc = scene();
  const auto f = replay::runFigure83(thesisMission(sc), sc, 10 * 0.3048);
  INFO(replay::formatFigure83(f));
  CHECK(f.building == "office_a");
  // "even with the large errors ... the map is still able to note the solid wall of the office building"
  CHECK(f.wall_coverage > 0.8);
  CHECK(f.wall_coverage_exact > 0.8);
  // the errors spread the wall: over more cells and a wider band than without them
  CHECK(f.local_cells > f.local_cells_exact);
  CHECK(f.local_smear_m > f.local_smear_exact_m + 2 * 0.3048 * 4);  // at least two local cells wider
  CHECK(f.local_smear_m < 4 * 10 * 0.3048);                         // but not the whole +-2 sigma band and more
  // the same errors in the nav estimate's position instead: the 3-cell local map jumps with every pose and
  // keeps little, but the global map, which accumulates, still holds the wall along most of its width
  const auto nav = replay::runFigure83(thesisMission(sc), sc, 10 * 0.3048, replay::Figure83Errors::kNavigation);
  INFO(replay::formatFigure83(nav));
  CHECK(nav.wall_coverage > 0.7);
  CHECK(nav.local_cells < f.local_cells_exact);
}

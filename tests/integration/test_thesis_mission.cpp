// config/thesis.yaml through the running processes: the thesis' example flight
// (config/missions/thesis-1.yaml) at 10x, every component on its section of
// the thesis' parameters, against the same flight run offline through the same
// stages (replay::simulateMission; docs/thesis-reproduction.md).
#include "helpers.hpp"
#include "thesis_setup.hpp"

#include "helimap/io/map_files.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <iostream>

using namespace helimap;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

TEST_CASE(
    "config/thesis.yaml in the running processes: the thesis' example flight at 10x gives the offline "
    "thesis-mode map",
    "[integration][mission][thesis]") {
  const std::string out = "/tmp/helimap_it_thesis_" + std::to_string(::getpid());
  fs::remove_all(out);
  testing::Mission m("config/missions/thesis-1.yaml", {"--speed", "10"}, out);
  const int st = m.wait(180s);
  INFO(m.log().substr(m.log().size() > 6000 ? m.log().size() - 6000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  const core::KdTree live = io::loadAnyMap(out + "/state/vehicle1.hmap");
  // the thesis' tree, as the processes were configured
  CHECK(live.options().cover_test == core::CoverTest::kThesisX1);
  CHECK(live.options().split_children == core::SplitChildren::kInitValue);
  CHECK(live.options().add_mode == core::AddMode::kAdd);
  CHECK(live.options().outside == core::OutsideBoxes::kMarkBorder);
  CHECK_FALSE(live.options().grow);

  const std::string src = testing::srcDir();
  const auto sc = thesis::thesisScene(src);
  std::shared_ptr<core::KdTree> offline;
  replay::simulateMission(thesis::thesisMission(src, sc), sc.world, sc.flight, {}, [&](const replay::SimulatedStep& s) {
    offline = std::make_shared<core::KdTree>(s.mapper.tree());
  });
  REQUIRE(offline);
  const auto g = replay::compareClasses(*offline, live, offline->options().initial_box, 1.0);
  const double same = double(g.same) / std::max<size_t>(1, g.cells);
  const double occ = double(g.occupied_both) / std::max<size_t>(1, g.occupied_a);
  std::cout << "thesis mission: processes " << live.leafCount() << " leaves, offline " << offline->leafCount()
            << "; same class at " << same << " of " << g.cells << " known points, occupied offline and live " << occ
            << std::endl;
  // Not cell for cell: the processes sample the laser through the ASCII protocol on the driver's clock
  // and integrate as batches arrive; the map's content must agree all the same.
  CHECK(std::abs(double(live.leafCount()) - double(offline->leafCount())) < 0.2 * double(offline->leafCount()));
  CHECK(same > 0.9);
  CHECK(occ > 0.8);
}

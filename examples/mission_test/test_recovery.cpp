// The shared map survives a crash of the merger: the urban mission runs under
// helimap's harness until the shared map holds warehouse_2's walls, the merger
// is killed, and the map it comes back with holds them still.
#define CATCH_CONFIG_RUNNER
#include <helimap/testing/harness.hpp>

#include <catch2/catch.hpp>

using namespace helimap;
using namespace std::chrono_literals;

// Occupied cells of `map` within 1 m of warehouse_2's walls (config/worlds/urban.yaml:
// centre N -50 E 25, 20 m by 12 m turned 90 degrees, 10 m high).
size_t wallCells(const std::optional<core::KdTree>& map) {
  const core::Box outer{{-57, 14, -11}, {-43, 36, 0}}, inner{{-55, 16, -11}, {-45, 34, 0}};
  size_t n = 0;
  if (map)
    map->forEachLeaf([&](const core::Leaf& l) {
      n += l.value > 0 && outer.contains(l.box.center()) && !inner.contains(l.box.center());
    });
  return n;
}

TEST_CASE("the shared map keeps a building's walls across a crash of the merger") {
  // 5x: fast, with room for a slow host (at 10x a loaded machine saw the walls only as the flights
  // ended, and a merger killed while the mission drains is not restarted)
  testing::Mission mission("config/missions/urban-3.yaml", {"--speed", "5"});
  const dds::Participant& p = mission.participant();
  size_t before = 0, after = 0;
  REQUIRE(dds::waitFor([&] { return (before = wallCells(testing::fetchMap(p, 0, 10s))) >= 60; }, 180s));
  const pid_t merger = mission.pidOf("map_merger");
  REQUIRE(mission.kill("map_merger"));
  REQUIRE(mission.waitForRestart("map_merger", merger, 30s));
  REQUIRE(dds::waitFor([&] { return (after = wallCells(testing::fetchMap(p, 0, 10s))) >= before; }, 60s));
  INFO("wall cells before the crash " << before << ", after " << after);
  CHECK(mission.stop() != -1);
}

int main(int argc, char** argv) {
  testing::enterPrivateNetwork(argc, argv);  // a network of its own (as root), else loopback on this host
  testing::useLoopback();
  return Catch::Session().run(argc, argv);
}

// Helicopters read the shared map back: a wall that only vehicle 1 has seen is
// in vehicle 2's local window (its prior layer, answered by its local-window
// queries) while vehicle 2's laser faces away from it; a vehicle without
// read-back does not know it; and vehicle 2's own map and deltas never carry it.
#include "helpers.hpp"

#include "helimap/io/map_files.hpp"
#include "helimap/live/live.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <iostream>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {
std::vector<std::string> proc(const std::string& exe, int v, std::vector<std::string> extra) {
  std::vector<std::string> a{testing::binDir() + "/" + exe, "--vehicle-id", std::to_string(v)};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}
}  // namespace

TEST_CASE(
    "read-back: another vehicle's wall appears in a vehicle's window before its own laser sees it, never in its own "
    "map",
    "[integration][live][readback][slow]") {
  const std::string out = "/tmp/helimap_it_rb_" + std::to_string(::getpid());
  fs::remove_all(out);
  const std::string state = "state_dir=" + out + "/state";
  Child merger({testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", state,
                "--set", "publish_period_s=0.5"});
  std::vector<std::unique_ptr<Child>> ps;
  auto add = [&](std::vector<std::string> a) { ps.push_back(std::make_unique<Child>(std::move(a))); };
  // vehicle 1 faces office_a's north face; 2 (read-back on) and 3 (off) hover at the same place facing away
  for (int v : {1, 2, 3}) {
    const std::string plan = v == 1 ? "tests/data/hover.yaml" : "tests/data/hover_north.yaml";
    add(proc(
        "helimap-local-mapper", v,
        {"--config", "config/local_mapper.yaml", "--set", std::string("readback=") + (v == 2 ? "shared" : "off")}));
    if (v != 3)
      add(proc("helimap-global-mapper", v,
               {"--config", "config/global_mapper.yaml", "--set", state, "--set", "delta_period_s=0.3"}));
    add(proc("helimap-nav-source", v, {"--config", "config/nav_source.yaml", "--set", "flight_plan=" + plan}));
    add(proc("helimap-scanner-driver", v,
             {"--config", "config/scanner_driver.yaml", "--set", "sim.flight_plan=" + plan}));
  }
  dds::Participant p(testing::testDomain());
  live::QueryClient client(p);
  REQUIRE(client.waitForServer(15s));
  // the wall as the shared map has it: a ray south from the hover point
  core::QueryRequest ray;
  ray.kind = core::QueryKind::kRay;
  ray.point = core::Vec3(52, -20.25, -9.25);  // a cell centre: no ray along a cell boundary
  ray.point2 = core::Vec3(-1, 0, 0);
  ray.range_m = 15;
  live::CallResult shared;
  REQUIRE(dds::waitFor(
      [&] {
        shared = client.call(0, ray, 1000ms);
        return shared.answer.error == core::QueryError::kOk && shared.answer.found;
      },
      40s));
  const core::Vec3 wall = shared.answer.cell.center();
  INFO("wall cell " << wall.transpose() << " at " << shared.answer.distance_m << " m");
  // vehicle 2's window knows it (read back), vehicle 3's does not
  core::QueryRequest at;
  at.point = wall;
  live::CallResult v2, v3;
  REQUIRE(dds::waitFor(
      [&] {
        v2 = client.call(2, at, 1000ms);
        return v2.answer.error == core::QueryError::kOk && v2.answer.found && v2.answer.value > 0;
      },
      10s));
  v3 = client.call(3, at, 1000ms);
  REQUIRE(v3.answer.error == core::QueryError::kOk);
  CHECK(v3.answer.value == 0);  // unknown without read-back: its own laser never looked there
  const auto r2 = client.call(2, ray, 1000ms);
  CHECK(r2.answer.found);  // obstacle avoidance on vehicle 2's window sees the wall
  CHECK(std::abs(r2.answer.distance_m - shared.answer.distance_m) < 1.0);
  const auto r3 = client.call(3, ray, 1000ms);
  CHECK_FALSE(r3.answer.found);
  std::cout << "wall at " << shared.answer.distance_m << " m: vehicle 2 (read-back) value " << v2.answer.value
            << ", vehicle 3 (off) value " << v3.answer.value << std::endl;

  for (auto& c : ps) c->signal(SIGTERM);
  for (auto& c : ps) c->wait(20s);
  merger.signal(SIGTERM);
  REQUIRE(merger.wait(20s) == 0);
  // vehicle 2's own map never got the read-back wall; the shared value there is vehicle 1's alone
  const core::KdTree m1 = io::loadAnyMap(out + "/state/vehicle1.hmap");
  const core::KdTree m2 = io::loadAnyMap(out + "/state/vehicle2.hmap");
  const core::KdTree sh = io::loadAnyMap(out + "/state/shared.hmap");
  const auto l1 = m1.leafAt(wall), l2 = m2.leafAt(wall), ls = sh.leafAt(wall);
  REQUIRE(l1);
  REQUIRE(ls);
  CHECK(l1->value > 0);
  CHECK((!l2 || l2->value == 0));
  CHECK(ls->value == l1->value);  // no evidence counted twice
  size_t occ2 = 0;
  m2.forEachLeaf([&](const core::Leaf& l) { occ2 += l.value > 0 && l.box.center().x() < 46; });
  CHECK(occ2 == 0);  // nothing of office_a's north face (x < 46) in vehicle 2's own map
}

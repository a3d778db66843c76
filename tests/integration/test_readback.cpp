// Helicopters read the shared map back: a wall that only vehicle 1 has seen is
// in vehicle 2's local window (its prior layer, answered by its local-window
// queries) while vehicle 2's laser faces away from it; a vehicle without
// read-back does not know it; and vehicle 2's own map and deltas never carry it.
#include "helpers.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/live/live.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <iostream>
#include <regex>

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

TEST_CASE(
    "target verification: an obstacle of the prior seen through is cleared and reported, one it lacked is reported "
    "new, and mapctl diff shows both",
    "[integration][live][readback][slow]") {
  const std::string out = "/tmp/helimap_it_verify_" + std::to_string(::getpid());
  fs::remove_all(out);
  fs::create_directories(out);
  // the a-priori map: a fake obstacle in the open between the vehicle and office_a, and no office_a at all
  core::KdTreeOptions o;
  o.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
  o.min_cell_size_m = 0.5;
  core::KdTree prior(o);
  const core::Box fake{core::Vec3(48, -21.5, -10.5), core::Vec3(49.5, -18.5, -8.5)};
  REQUIRE(prior.addBox(fake, 2000));
  io::atomicWriteFile(out + "/prior.hmap", core::encodeMap(prior, "test prior\n"));
  // handed to the vehicle as an OctoMap file (what another tool would give it)
  Child bt({testing::binDir() + "/helimap-mapctl", "export", out + "/prior.hmap", "--bt", out + "/prior.bt"});
  REQUIRE(bt.wait(30s) == 0);

  dds::Participant p(testing::testDomain());
  dds::Subscription<helimap_msg_MapChangeEvent> events(p, dds::topics::kMapChanges, dds::profiles::delta());
  const std::string state = "state_dir=" + out + "/state";
  Child lm(proc(
      "helimap-local-mapper", 1,
      {"--config", "config/local_mapper.yaml", "--set", "readback=prior", "--set", "prior_file=" + out + "/prior.bt"}));
  Child gm(proc("helimap-global-mapper", 1,
                {"--config", "config/global_mapper.yaml", "--set", state, "--set", "send_deltas=false"}));
  Child nav(proc("helimap-nav-source", 1,
                 {"--config", "config/nav_source.yaml", "--set", "flight_plan=tests/data/hover.yaml"}));
  Child drv(proc("helimap-scanner-driver", 1,
                 {"--config", "config/scanner_driver.yaml", "--set", "sim.flight_plan=tests/data/hover.yaml"}));
  size_t vanished_in_fake = 0, new_on_wall = 0, other = 0;
  REQUIRE(dds::waitFor(
      [&] {
        events.take([&](const helimap_msg_MapChangeEvent& e, const dds_sample_info_t&) {
          const core::Vec3 c(0.5 * (e.cell.lo_m[0] + e.cell.hi_m[0]), 0.5 * (e.cell.lo_m[1] + e.cell.hi_m[1]),
                             0.5 * (e.cell.lo_m[2] + e.cell.hi_m[2]));
          if (e.kind == helimap_msg_CHANGE_VANISHED_OBSTACLE && e.prior_value > 0 && c.x() > fake.lo.x() &&
              c.x() < fake.hi.x())
            ++vanished_in_fake;
          else if (e.kind == helimap_msg_CHANGE_NEW_OBSTACLE && e.prior_value == 0 && c.x() < 47 && c.x() > 43)
            ++new_on_wall;
          else
            ++other;
        });
        return vanished_in_fake >= 2 && new_on_wall >= 10;
      },
      40s));
  // the fused view no longer sees the vanished obstacle where it was seen through
  live::QueryClient client(p);
  REQUIRE(client.waitForServer(10s));
  core::QueryRequest ray;
  ray.kind = core::QueryKind::kRay;
  ray.point = core::Vec3(52, -20.25, -9.25);
  ray.point2 = core::Vec3(-1, 0, 0);
  ray.range_m = 15;
  live::CallResult r;
  const bool cleared = dds::waitFor(
      [&] {
        r = client.call(1, ray, 1000ms);
        return r.answer.error == core::QueryError::kOk && r.answer.found && r.answer.distance_m > 5.0;
      },
      20s);
  CHECK(cleared);  // not the fake obstacle (at 2.5-4 m) once seen through there: the real wall (~6 m)
  std::cout << "verification: " << vanished_in_fake << " vanished cells of the fake obstacle, " << new_on_wall
            << " new cells of office_a's face, " << other << " other events; ray hits at " << r.answer.distance_m
            << " m" << std::endl;
  for (Child* c : {&drv, &nav, &lm, &gm}) c->signal(SIGTERM);
  for (Child* c : {&drv, &nav, &lm, &gm}) c->wait(20s);
  // helimap-mapctl diff of the prior against what the vehicle mapped shows both changes
  Child diff(
      {testing::binDir() + "/helimap-mapctl", "diff", out + "/prior.hmap", out + "/state/vehicle1.hmap", "--json"});
  REQUIRE(diff.wait(30s) == 0);
  const std::string d = diff.output();
  INFO(d);
  const std::regex a("\"occupied_only_in_a\":([0-9]+)"), b("\"occupied_only_in_b\":([0-9]+)");
  std::smatch ma, mb;
  REQUIRE(std::regex_search(d, ma, a));
  REQUIRE(std::regex_search(d, mb, b));
  CHECK(std::stoul(ma[1]) > 0);  // vanished: occupied only in the prior
  CHECK(std::stoul(mb[1]) > 0);  // new: occupied only in the vehicle's map
}

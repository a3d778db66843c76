// The demonstration of the live map (config/missions/shared-avoid.yaml):
// helicopter 2's direct route to its goal crosses office_a, which only
// helicopter 1 has mapped; its planner, on a replica of the live shared map,
// replans around the building while helicopter 2 is still farther from it than
// its laser reaches, and the simulated flight follows the new route keeping
// the clearance margin from every building.
#include "helpers.hpp"

#include "helimap/config/core_options.hpp"
#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"

#include <catch2/catch.hpp>

#include <filesystem>
#include <iostream>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {

// Distance from p to a building's solid (0 inside).
double distanceTo(const core::Building& b, const core::Vec3& p) {
  const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
  const double dn = p.x() - b.center_n, de = p.y() - b.center_e;
  const double u = c * dn + s * de, v = -s * dn + c * de;  // along length, along width
  const double du = std::max(0.0, std::abs(u) - b.length / 2), dv = std::max(0.0, std::abs(v) - b.width / 2);
  const double dz = p.z() < -b.height ? -b.height - p.z() : (p.z() > 0 ? p.z() : 0.0);
  return std::sqrt(du * du + dv * dv + dz * dz);
}

}  // namespace

TEST_CASE(
    "shared avoidance: helicopter 2 replans around a building only helicopter 1 has mapped, before its laser can see "
    "it",
    "[integration][live][planner][slow]") {
  const core::World world = config::loadWorld(testing::srcDir() + "/config/worlds/urban.yaml");
  const core::Building* office_a = nullptr;
  for (const auto& b : world.buildings)
    if (b.name == "office_a") office_a = &b;
  REQUIRE(office_a);
  const core::Vec3 start(30, -75, -9), goal(30, 22, -9);
  // without the shared map the direct route would have crossed office_a
  bool crosses = false;
  for (int k = 0; k <= 200; ++k) crosses = crosses || distanceTo(*office_a, start + (goal - start) * (k / 200.0)) == 0;
  REQUIRE(crosses);

  const std::string out = "/tmp/helimap_it_avoid_" + std::to_string(::getpid());
  fs::remove_all(out);
  // the mission is secured: watch it with an identity of its PKI
  const std::string observer = testing::observerIdentity(out);
  REQUIRE(!observer.empty());
  dds::Participant p(static_cast<dds_domainid_t>(testing::testDomain()), dds::Identity::fromDirectory(observer),
                     dds::Partitions::site());
  dds::Subscription<helimap_msg_Route> routes(p, dds::topics::kRoute, dds::profiles::route(),
                                              dds::Qos::reliableAll(1000ms));
  dds::Subscription<helimap_msg_NavState> nav(p, dds::topics::kNavState, dds::profiles::nav(), dds::profiles::nav(64));
  struct RouteSeen {
    uint8_t reason;
    int64_t start_ns;
    std::vector<core::Vec3> wp;
    core::Vec3 vehicle_at;
  };
  std::vector<RouteSeen> seen;  // mutable: the first gets its start prepended
  std::vector<std::pair<int64_t, core::Vec3>> flown;
  core::Vec3 last = core::Vec3::Constant(NAN);
  Child l({testing::binDir() + "/helimap-launch", "config/missions/shared-avoid.yaml", "--out", out});
  auto pump = [&] {
    nav.take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) {
      if (m.vehicle_id != 2) return;
      last = core::Vec3(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
      flown.emplace_back(m.stamp_ns, last);
    });
    routes.take([&](const helimap_msg_Route& r, const dds_sample_info_t&) {
      if (r.vehicle_id != 2) return;
      RouteSeen s{r.reason, r.start_stamp_ns, {}, last};
      for (const auto& w : dds::view<helimap_msg_PathPoint>(r.waypoints))
        s.wp.emplace_back(w.ned_m[0], w.ned_m[1], w.ned_m[2]);
      seen.push_back(s);
    });
  };
  int st = -1;
  const auto end = std::chrono::steady_clock::now() + 280s;
  while (std::chrono::steady_clock::now() < end) {
    pump();
    if (::waitpid(l.pid(), &st, WNOHANG) == l.pid()) break;
    std::this_thread::sleep_for(20ms);
  }
  pump();
  const std::string log = l.output();
  INFO(log.substr(log.size() > 6000 ? log.size() - 6000 : 0));
  REQUIRE(WIFEXITED(st));
  REQUIRE(WEXITSTATUS(st) == 0);
  REQUIRE(!seen.empty());
  // its first route was already replanned on the shared map, while helicopter 2 was out of its laser's reach
  auto routeMin = [&](const RouteSeen& x) {
    double m = 1e9;
    for (size_t i = 0; i + 1 < x.wp.size(); ++i)
      for (int k = 0; k <= 50; ++k)
        m = std::min(m, distanceTo(*office_a, x.wp[i] + (x.wp[i + 1] - x.wp[i]) * (k / 50.0)));
    return m;
  };
  // (a direct route first is allowed: the map may not show the building on it yet)
  auto it = std::find_if(seen.begin(), seen.end(),
                         [](const RouteSeen& x) { return x.reason == helimap_msg_ROUTE_REPLANNED; });
  REQUIRE(it != seen.end());
  auto first = *it;
  REQUIRE(first.vehicle_at.allFinite());
  const double at_replan = distanceTo(*office_a, first.vehicle_at);
  CHECK(at_replan > 19.812);
  first.wp.insert(first.wp.begin(), first.vehicle_at);
  const double first_min = routeMin(first);
  CHECK(first_min > 1.0);  // around office_a, not through it (later routes refine it with what it sees itself)
  const auto& r = seen.back();
  const double route_min = routeMin(r);
  CHECK(route_min >= 2.5);
  // the flight followed it: clearance from every building all along, and it arrived
  double flown_min = 1e9;
  std::string nearest;
  size_t after = 0;
  for (const auto& [t, pos] : flown) {
    if (t < r.start_ns) continue;
    ++after;
    for (const auto& b : world.buildings) {
      const double d = distanceTo(b, pos);
      if (d < flown_min) flown_min = d, nearest = b.name;
    }
  }
  std::cout << "shared avoid: " << seen.size() << " route(s); the first replanned at " << at_replan
            << " m from office_a, passing it at " << first_min << " m; the last " << r.wp.size()
            << " waypoints, min distance of the route " << route_min << " m, of the flight " << flown_min << " m ("
            << nearest << "), final position " << last.transpose() << std::endl;
  for (const auto& x : seen) {
    std::cout << "  route (" << (x.reason == helimap_msg_ROUTE_REPLANNED ? "replanned" : "direct") << ") from "
              << x.vehicle_at.transpose() << ":";
    for (const auto& w : x.wp) std::cout << " (" << w.transpose() << ")";
    std::cout << std::endl;
  }
  CHECK(after > 100);
  CHECK(flown_min >= 2.5);  // clearance 3 m, minus the nav noise and the flight's corner cutting
  CHECK((last - goal).norm() < 2.5);
}

// Position fixes from the map over DDS: a helicopter loses GPS for 40 s over
// the urban block; helimap-position-fix registers its laser's sweeps against a
// map of the block made before (a prior survey's map file) and the nav source
// fuses the fixes, so the NavState it publishes stays near the true flight
// while the raw estimate drifts metres away.
#include "helpers.hpp"

#include "helimap/config/core_options.hpp"
#include "helimap/core/flight.hpp"
#include "helimap/dds/types.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <map>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {
// Watches one vehicle's NavState and PositionFix: the published and the raw estimate's horizontal error
// against the true flight while DEGRADED (from `from_s` of the flight on), the fixes by status.
struct Watch {
  std::vector<core::NavSample> truth;
  int64_t t0;
  uint32_t vehicle;
  double from_s, after_s;
  double ss_pub = 0, ss_raw = 0, worst_raw = 0, worst_pub = 0, last_corr = -1;
  size_t n = 0, degraded = 0;
  std::map<int, size_t> by_status;
  int64_t first_fix = -1, last_fix = -1;
  uint64_t map_version = 0;
  Watch(const std::string& plan, double delay_s, uint32_t v, double from, double after)
      : truth(core::simulateFlight(config::loadFlightPlan(plan).plan, 100)),
        t0(static_cast<int64_t>(delay_s * 1e9)),
        vehicle(v),
        from_s(from),
        after_s(after) {}
  [[nodiscard]] core::Vec3 trueAt(int64_t stamp) const {
    const double t = (stamp - t0) * 1e-9;
    const size_t i = std::min(truth.size() - 2, static_cast<size_t>(std::max(0.0, t * 100)));
    const double f = std::clamp(t * 100 - static_cast<double>(i), 0.0, 1.0);
    return truth[i].pose.position * (1 - f) + truth[i + 1].pose.position * f;
  }
  void poll(dds::Subscription<helimap_msg_NavState>& nav, dds::Subscription<helimap_msg_PositionFix>& fixes) {
    nav.take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) {
      if (m.vehicle_id != vehicle) return;
      const core::Vec3 pub(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
      const core::Vec3 corr(m.fix_correction_ned_m[0], m.fix_correction_ned_m[1], m.fix_correction_ned_m[2]);
      const double t = (m.stamp_ns - t0) * 1e-9;
      if (t > after_s) last_corr = corr.norm();
      if (m.quality != helimap_msg_NAV_QUALITY_DEGRADED) return;
      ++degraded;
      if (t < from_s) return;  // the first seconds: nothing has drifted yet
      const core::Vec3 tr = trueAt(m.stamp_ns);
      const double ep = (pub - tr).head<2>().norm(), er = (pub - corr - tr).head<2>().norm();
      ss_pub += ep * ep;
      ss_raw += er * er;
      worst_pub = std::max(worst_pub, ep);
      worst_raw = std::max(worst_raw, er);
      ++n;
    });
    fixes.take([&](const helimap_msg_PositionFix& f, const dds_sample_info_t&) {
      if (f.vehicle_id != vehicle) return;
      ++by_status[f.status];
      if (first_fix < 0) first_fix = f.stamp_ns;
      last_fix = f.stamp_ns;
      map_version = std::max(map_version, f.map_version);
    });
  }
  [[nodiscard]] double rms() const { return std::sqrt(ss_pub / std::max<size_t>(1, n)); }
  [[nodiscard]] double rmsRaw() const { return std::sqrt(ss_raw / std::max<size_t>(1, n)); }
  [[nodiscard]] size_t total() const {
    size_t t = 0;
    for (const auto& [s, c] : by_status) t += c;
    return t;
  }
  [[nodiscard]] size_t usable() { return by_status[helimap_msg_FIX_OK] + by_status[helimap_msg_FIX_DEGENERATE]; }
  void print(const char* what) {
    std::cout << "dropout (" << what << "): published nav rms " << rms() << " m (worst " << worst_pub
              << "), raw estimate rms " << rmsRaw() << " m (worst " << worst_raw << "); fixes " << total() << ": ok "
              << by_status[helimap_msg_FIX_OK] << ", partial " << by_status[helimap_msg_FIX_DEGENERATE]
              << ", too few points " << by_status[helimap_msg_FIX_TOO_FEW_POINTS] << ", too few inliers "
              << by_status[helimap_msg_FIX_TOO_FEW_INLIERS] << ", ambiguous " << by_status[helimap_msg_FIX_AMBIGUOUS]
              << ", no map " << by_status[helimap_msg_FIX_EMPTY_MAP] << std::endl;
  }
};
}  // namespace

TEST_CASE("position fixes: a 40 s GPS dropout over the block, the published nav kept on the true flight",
          "[integration][position_fix][slow]") {
  const std::string out = "/tmp/helimap_it_pfix_" + std::to_string(::getpid());
  fs::remove_all(out);
  fs::create_directories(out);
  const std::string bin = testing::binDir() + "/";
  // the map on board: an earlier survey of the same block (no dropout), replayed into a map file
  {
    Child cap({bin + "helimap-sim-capture", "--flight", "config/flights/survey-150.yaml", "--nav-out", out + "/nav.csv",
               "--laser-out", out + "/laser.txt"});
    REQUIRE(cap.wait(60s) == 0);
    Child rep({bin + "helimap-replay", "--nav", out + "/nav.csv", "--laser", out + "/laser.txt", "--calib",
               "config/laser_calib.yaml", "--export-csv", out + "/map.csv", "--save", out + "/ref.hmap"});
    REQUIRE(rep.wait(60s) == 0);
  }
  const std::string plan = "tests/data/dropout-urban.yaml";
  const double delay_s = 2;  // the mission runs at 4x (HELIMAP_MISSION_SPEED below)
  const int64_t epoch = static_cast<int64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  const std::vector<std::pair<std::string, std::string>> env{{"HELIMAP_MISSION_EPOCH_NS", std::to_string(epoch)},
                                                             {"HELIMAP_MISSION_SPEED", "4"}};
  dds::Participant p(testing::testDomain());
  dds::Subscription<helimap_msg_NavState> nav(p, dds::topics::kNavState, dds::profiles::nav(), dds::profiles::nav(256));
  dds::Subscription<helimap_msg_PositionFix> fixes(p, dds::topics::kPositionFix, dds::profiles::positionFix(),
                                                   dds::profiles::positionFix().keepLast(256));
  const std::string d = "start_delay_s=" + std::to_string(delay_s);
  Child fixer({bin + "helimap-position-fix", "--vehicle-id", "1", "--set", "reference=file", "--set",
               "prior_map=" + out + "/ref.hmap"},
              env);
  Child navs({bin + "helimap-nav-source", "--vehicle-id", "1", "--config", "config/nav_source.yaml", "--set",
              "flight_plan=" + plan, "--set", d, "--set", "fuse_fixes=true"},
             env);
  Child laser({bin + "helimap-scanner-driver", "--vehicle-id", "1", "--config", "config/scanner_driver.yaml", "--set",
               "sim.flight_plan=" + plan, "--set", "sim." + d},
              env);

  Watch w(plan, delay_s, 1, 57, 100);  // DEGRADED from 55 s to 95 s of the flight
  const auto deadline = std::chrono::steady_clock::now() + 90s;
  bool ended = false;
  while (std::chrono::steady_clock::now() < deadline && !ended) {
    w.poll(nav, fixes);
    ended = !navs.running();
    std::this_thread::sleep_for(50ms);
  }
  REQUIRE(ended);
  CHECK(navs.wait(10s) == 0);
  laser.signal(SIGTERM);
  fixer.signal(SIGTERM);
  CHECK(laser.wait(20s) == 0);
  CHECK(fixer.wait(20s) == 0);
  REQUIRE(w.n > 1000);
  w.print("prior map file");
  const double rms_pub = w.rms(), rms_raw = w.rmsRaw(), worst_raw = w.worst_raw;
  auto& by_status = w.by_status;
  const size_t total = w.total(), usable = w.usable();
  const int64_t t0 = w.t0, first_fix = w.first_fix, last_fix = w.last_fix;
  const double last_corr = w.last_corr;
  CHECK(w.degraded > 0);
  // The block seen by the thesis' laser (a 20 m horizontal fan at 9 m) has stretches with no wall in
  // reach, where the estimate drifts on from the last fix: rms 1.1 m against 2.9 m raw offline
  // (helimap-replay --score ... --position-fix, docs/position-fix.md).
  CHECK(worst_raw > 2.0);          // the dropout drifted metres
  CHECK(rms_pub < 0.7 * rms_raw);  // the fixes held the published estimate nearer the true flight
  CHECK(by_status[helimap_msg_FIX_OK] >= 5);
  CHECK(usable > total / 3);
  // fixes only while the nav was DEGRADED, and the correction fades after it
  CHECK((first_fix - t0) * 1e-9 > 54);
  CHECK((last_fix - t0) * 1e-9 < 96);
  CHECK(last_corr >= 0);
  CHECK(last_corr < 0.05);
}

TEST_CASE(
    "position fixes from the shared map: helicopter 2's 40 s dropout over what helicopter 1 mapped, through the "
    "merger",
    "[integration][position_fix][mission][slow]") {
  const std::string out = "/tmp/helimap_it_pfix_mission_" + std::to_string(::getpid());
  fs::remove_all(out);
  testing::Mission m("config/missions/gps-dropout.yaml", {"--speed", "4"}, out);
  const dds::Participant& p = m.participant();
  dds::Subscription<helimap_msg_NavState> nav(p, dds::topics::kNavState, dds::profiles::nav(), dds::profiles::nav(256));
  dds::Subscription<helimap_msg_PositionFix> fixes(p, dds::topics::kPositionFix, dds::profiles::positionFix(),
                                                   dds::profiles::positionFix().keepLast(256));
  // helicopter 2: 45 s on the ground, then the survey; DEGRADED from 100 s to 140 s of its flight
  Watch w("config/flights/gps-dropout-heli2.yaml", 2.0, 2, 102, 150);
  const auto deadline = std::chrono::steady_clock::now() + 240s;
  while (std::chrono::steady_clock::now() < deadline && m.launcher().running()) {
    w.poll(nav, fixes);
    std::this_thread::sleep_for(50ms);
  }
  const int st = m.wait(60s);
  INFO(m.log().substr(m.log().size() > 6000 ? m.log().size() - 6000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  REQUIRE(w.n > 1000);
  w.print("shared map");
  CHECK(w.worst_raw > 2.0);
  CHECK(w.rms() < 0.7 * w.rmsRaw());
  CHECK(w.by_status[helimap_msg_FIX_OK] >= 5);
  CHECK(w.map_version > 0);  // made against the shared map (a replica's version), not a file
  CHECK((w.first_fix - w.t0) * 1e-9 > 99);
  CHECK((w.last_fix - w.t0) * 1e-9 < 141);
  CHECK(w.last_corr >= 0);
  CHECK(w.last_corr < 0.05);
}

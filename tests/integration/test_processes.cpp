// Processes: bad configuration, the launcher's restart policy, the scanner
// driver through a pty, and a stalled nav source stopping integration.
#include "helpers.hpp"

#include "helimap/dds/types.hpp"

#include <catch2/catch.hpp>

#include <iostream>
#include <regex>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;

TEST_CASE("a bad config stops startup with a message naming the file and the key", "[integration][config]") {
  const std::string bad = testing::writeFile("bad_local.yaml", "local_map:\n  cell_size_m: -3\n");
  Child c({testing::binDir() + "/helimap-local-mapper", "--config", bad, "--vehicle-id", "1"});
  const int st = c.wait(10s);
  REQUIRE(st != -1);
  CHECK(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 2);
  CHECK_THAT(c.output(), Catch::Contains(bad) && Catch::Contains("local_map.cell_size_m") && Catch::Contains("expected"));
  const std::string unknown = testing::writeFile("unknown.yaml", "update_rat: 4\n");
  Child u({testing::binDir() + "/helimap-local-mapper", "--config", unknown, "--vehicle-id", "1"});
  REQUIRE(u.wait(10s) != -1);
  CHECK_THAT(u.output(), Catch::Contains("update_rat") && Catch::Contains("unknown key"));
  Child s({testing::binDir() + "/helimap-nav-source", "--vehicle-id", "1", "--set", "rate_hz=fast"});
  REQUIRE(s.wait(10s) != -1);
  CHECK_THAT(s.output(), Catch::Contains("rate_hz") && Catch::Contains("a number"));
  Child v({testing::binDir() + "/helimap-global-mapper"});
  REQUIRE(v.wait(10s) != -1);
  CHECK_THAT(v.output(), Catch::Contains("--vehicle-id"));
}

namespace {
std::vector<int> pidsOf(const std::string& log, const std::string& label) {
  std::vector<int> pids;
  const std::regex re("started " + label + " \\(pid ([0-9]+)\\)");
  for (auto it = std::sregex_iterator(log.begin(), log.end(), re); it != std::sregex_iterator(); ++it)
    pids.push_back(std::stoi((*it)[1]));
  return pids;
}
}  // namespace

TEST_CASE("the launcher restarts a killed process with backoff and gives up after the limit", "[integration][launch]") {
  const std::string m = testing::writeFile("crash.yaml",
                                           "name: crash-test\n"
                                           "vehicles: 0\n"
                                           "restart: {max_restarts: 2, backoff_s: 0.2, backoff_max_s: 0.4}\n"
                                           "post_process: false\n"
                                           "site:\n"
                                           "  - {name: sleeper, exe: /bin/sleep, args: ['120']}\n");
  Child l({testing::binDir() + "/helimap-launch", m, "--out", "/tmp/helimap_it_crash_out"});
  for (int k = 0; k < 3; ++k) {
    REQUIRE(dds::waitFor([&] { return static_cast<int>(pidsOf(l.output(), "sleeper").size()) > k; }, 10s));
    const int pid = pidsOf(l.output(), "sleeper")[k];
    ::kill(pid, SIGKILL);
    if (k < 2) REQUIRE(l.waitFor("restart " + std::to_string(k + 1) + "/2", 5s));
  }
  const int st = l.wait(10s);
  REQUIRE(st != -1);
  CHECK(WEXITSTATUS(st) == 3);
  CHECK_THAT(l.output(), Catch::Contains("keeps crashing"));
  // a process that cannot start: a clear error, exit 2
  const std::string n = testing::writeFile("nostart.yaml",
                                           "name: nostart\nvehicles: 0\npost_process: false\n"
                                           "site:\n  - {name: ghost, exe: /nonexistent/helimap-ghost}\n");
  Child g({testing::binDir() + "/helimap-launch", n, "--out", "/tmp/helimap_it_crash_out"});
  const int gs = g.wait(10s);
  REQUIRE(gs != -1);
  CHECK(WEXITSTATUS(gs) == 2);
  CHECK_THAT(g.output(), Catch::Contains("ghost cannot start"));
  // a bad mission file names the key
  const std::string b = testing::writeFile("badmission.yaml", "name: x\nvehicles: [1]\nper_vehicle:\n  - {name: a, exe: b, colour: red}\n");
  Child bm({testing::binDir() + "/helimap-launch", b});
  REQUIRE(bm.wait(10s) != -1);
  CHECK_THAT(bm.output(), Catch::Contains("per_vehicle[0].colour"));
}

TEST_CASE("the simulated laser feeds a pty at the real rate, scanner_driver publishes ScanBatch", "[integration][driver]") {
  Child d({testing::binDir() + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml", "--vehicle-id", "4",
           "--set", "sim.flight_plan=tests/data/hover.yaml"});
  dds::Participant p(testing::testDomain());
  const auto q = dds::profiles::scan();
  dds::Topic<helimap_msg_ScanBatch> t(p, dds::topics::kScanBatch, q);
  dds::Reader<helimap_msg_ScanBatch> r(p, t, q);
  REQUIRE(r.waitForWriters(1, 10s));
  size_t batches = 0, samples = 0, hits = 0;
  int64_t first = 0, last = 0;
  double min_az = 10, max_az = -10;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < 3s) {
    r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
      if (b.vehicle_id != 4) return;
      if (batches == 0) first = b.first_stamp_ns;
      CHECK(b.first_stamp_ns >= last);
      last = b.first_stamp_ns;
      ++batches;
      CHECK(b.sample_period_ns == 2'000'000);
      for (uint32_t i = 0; i < b.samples._length; ++i) {
        const auto& s = b.samples._buffer[i];
        CHECK(s.slot < 25);
        min_az = std::min<double>(min_az, s.azimuth_rad);
        max_az = std::max<double>(max_az, s.azimuth_rad);
        hits += s.status == helimap_msg_SAMPLE_HIT;
        ++samples;
      }
    });
    std::this_thread::sleep_for(20ms);
  }
  const double span_s = (last - first) * 1e-9;
  std::cout << "scan batches: " << batches << " in " << span_s << " s of stamps, " << samples << " samples, " << hits
            << " hits" << std::endl;
  CHECK(batches >= 40);                           // 20 Hz for ~3 s
  CHECK(samples >= 0.9 * 500 * span_s);          // 500 Hz, few rejected
  CHECK(hits > 100);                              // office_a is in front
  CHECK(min_az < -1.3);                           // the sweep reaches -80°
  CHECK(max_az > 1.3);                            // ... and +80°
  CHECK(d.stop() == 0);
}

TEST_CASE("a stalled nav source (SIGSTOP) stops scan integration within the deadline + 50 ms, SIGCONT resumes it", "[integration][nav]") {
  const std::vector<std::string> common{"--vehicle-id", "5"};
  Child lm({testing::binDir() + "/helimap-local-mapper", "--config", "config/local_mapper.yaml", "--vehicle-id", "5", "--set",
            "update_rate=1"});
  Child nav({testing::binDir() + "/helimap-nav-source", "--config", "config/nav_source.yaml", "--vehicle-id", "5", "--set",
             "flight_plan=tests/data/hover.yaml"});
  Child drv({testing::binDir() + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml", "--vehicle-id", "5",
             "--set", "sim.flight_plan=tests/data/hover.yaml"});
  dds::Participant p(testing::testDomain());
  dds::Topic<helimap_msg_LocalMapSnapshot> t(p, dds::topics::kLocalMap, dds::profiles::snapshot());
  dds::Reader<helimap_msg_LocalMapSnapshot> r(p, t, dds::profiles::snapshot());
  std::vector<std::chrono::steady_clock::time_point> arrivals;
  auto pump = [&](std::chrono::milliseconds d) {
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      r.take([&](const helimap_msg_LocalMapSnapshot& s, const dds_sample_info_t&) {
        if (s.vehicle_id == 5 && s.kind == helimap_msg_SNAPSHOT_WINDOW) arrivals.push_back(std::chrono::steady_clock::now());
      });
      std::this_thread::sleep_for(2ms);
    }
  };
  REQUIRE(dds::waitFor([&] {
    pump(50ms);
    return arrivals.size() > 20;
  }, 20s));
  nav.signal(SIGSTOP);
  const auto stopped = std::chrono::steady_clock::now();
  arrivals.clear();
  pump(1500ms);
  const auto last_during = arrivals.empty() ? stopped : arrivals.back();
  const double ms = std::chrono::duration<double, std::milli>(last_during - stopped).count();
  std::cout << "last integration " << ms << " ms after SIGSTOP (deadline 250 ms)" << std::endl;
  CHECK(ms <= 250 + 50);
  nav.signal(SIGCONT);
  arrivals.clear();
  pump(2000ms);
  CHECK(arrivals.size() > 10);  // resumed: about 20 per second
  CHECK_THAT(lm.output(), Catch::Contains("integration stopped") && Catch::Contains("integration resumed"));
}

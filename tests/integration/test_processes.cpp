// Processes: bad configuration, the launcher's restart policy, the scanner
// driver through a pty, and a stalled nav source stopping integration.
#include "helpers.hpp"

#include "helimap/dds/types.hpp"

#include <catch2/catch.hpp>

#include <iostream>
#include <map>
#include <regex>
#include <set>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <termios.h>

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
  CHECK_THAT(c.output(),
             Catch::Contains(bad) && Catch::Contains("local_map.cell_size_m") && Catch::Contains("expected"));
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
                                           "name: nostart\nvehicles: 0\n"
                                           "site:\n  - {name: ghost, exe: /nonexistent/helimap-ghost}\n");
  Child g({testing::binDir() + "/helimap-launch", n, "--out", "/tmp/helimap_it_crash_out"});
  const int gs = g.wait(10s);
  REQUIRE(gs != -1);
  CHECK(WEXITSTATUS(gs) == 2);
  CHECK_THAT(g.output(), Catch::Contains("ghost cannot start"));
  // a bad mission file names the key
  const std::string b = testing::writeFile(
      "badmission.yaml", "name: x\nvehicles: [1]\nper_vehicle:\n  - {name: a, exe: b, colour: red}\n");
  Child bm({testing::binDir() + "/helimap-launch", b});
  REQUIRE(bm.wait(10s) != -1);
  CHECK_THAT(bm.output(), Catch::Contains("per_vehicle[0].colour"));
}

namespace {
// The scanner driver under test (config/scanner_driver.yaml, then each KEY=VALUE) and a reader of its batches.
Child scannerDriver(const std::string& vehicle, const std::vector<std::string>& sets) {
  std::vector<std::string> args{testing::binDir() + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml",
                                "--vehicle-id", vehicle};
  for (const auto& kv : sets) {
    args.push_back("--set");
    args.push_back(kv);
  }
  return Child(args);
}
struct ScanTap {
  dds::Participant p{static_cast<dds_domainid_t>(testing::testDomain())};
  dds::Topic<helimap_msg_ScanBatch> t{p, dds::topics::kScanBatch, dds::profiles::scan()};
  dds::Reader<helimap_msg_ScanBatch> r{p, t, dds::profiles::scan()};
};
}  // namespace

TEST_CASE("the simulated laser feeds a pty at the real rate, scanner_driver publishes ScanBatch",
          "[integration][driver]") {
  Child d = scannerDriver("4", {"sim.flight_plan=tests/data/hover.yaml"});
  ScanTap tap;
  auto& r = tap.r;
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
  CHECK(batches >= 40);                  // 20 Hz for ~3 s
  CHECK(samples >= 0.9 * 500 * span_s);  // 500 Hz, few rejected
  CHECK(hits > 100);                     // office_a is in front
  CHECK(min_az < -1.3);                  // the sweep reaches -80°
  CHECK(max_az > 1.3);                   // ... and +80°
  CHECK(d.stop() == 0);
}

TEST_CASE("the simulated laser inline (no pty, no thread) gives the samples the pty gives, at the same rate",
          "[integration][driver]") {
  // two drivers hovering in front of office_a with a noiseless laser (same seed): vehicle 4 through
  // the pty, vehicle 6 inline. In the hover each angle count has one range, so the two streams'
  // angle -> range tables must agree wherever both have the angle.
  const std::vector<std::string> quiet{"sim.flight_plan=tests/data/hover.yaml",
                                       "sim.range_sigma_m=0",
                                       "sim.spurious_prob=0",
                                       "sim.dropout_prob=0",
                                       "batch_rate_hz=50",
                                       "sim.write_period_ms=10"};
  auto with = [&](std::vector<std::string> v, const std::string& kv) {
    v.push_back(kv);
    return v;
  };
  Child pty = scannerDriver("4", with(quiet, "sim.transport=pty"));
  Child inl = scannerDriver("6", with(quiet, "sim.transport=inline"));
  ScanTap tap;
  REQUIRE(tap.r.waitForWriters(2, 10s));
  struct Stream {
    std::map<uint8_t, std::set<uint16_t>> ranges;  // angle count -> range counts seen (hover only)
    size_t batches = 0, samples = 0, hits = 0;
    int64_t first = 0, last = 0;
  };
  std::map<uint32_t, Stream> st;
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < 6s) {
    tap.r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
      if (b.vehicle_id != 4 && b.vehicle_id != 6) return;
      if (b.first_stamp_ns < 3'000'000'000) return;  // the takeoff (2.25 s) is over
      Stream& x = st[b.vehicle_id];
      if (x.batches == 0) x.first = b.first_stamp_ns;
      CHECK(b.first_stamp_ns >= x.last);
      x.last = b.first_stamp_ns;
      ++x.batches;
      for (uint32_t i = 0; i < b.samples._length; ++i) {
        const auto& s = b.samples._buffer[i];
        ++x.samples;
        if (s.status != helimap_msg_SAMPLE_HIT) continue;
        ++x.hits;
        x.ranges[s.angle_count].insert(s.range_count);
      }
    });
    std::this_thread::sleep_for(20ms);
  }
  REQUIRE(st.count(4) == 1);
  REQUIRE(st.count(6) == 1);
  size_t common = 0, differ = 0;
  for (const auto& [angle, rs] : st[6].ranges) {
    const auto it = st[4].ranges.find(angle);
    if (it == st[4].ranges.end()) continue;
    ++common;
    if (rs != it->second) ++differ;
  }
  for (const uint32_t v : {4u, 6u}) {
    const Stream& x = st[v];
    const double span_s = (x.last - x.first) * 1e-9;
    std::cout << "vehicle " << v << (v == 4 ? " (pty)" : " (inline)") << ": " << x.batches << " batches in " << span_s
              << " s of stamps, " << x.samples << " samples, " << x.hits << " hits, " << x.ranges.size()
              << " angles hit" << std::endl;
    CHECK(span_s > 1.5);
    CHECK(x.samples >= 0.95 * 500 * span_s);  // 500 Hz, none lost
    CHECK(x.batches >= 0.9 * 50 * span_s);    // 50 Hz
    CHECK(x.hits > 200);
  }
  std::cout << common << " angle counts in both streams, " << differ << " with different ranges" << std::endl;
  CHECK(common > 50);
  CHECK(differ == 0);
  CHECK_THAT(inl.output(), Catch::Contains("sim.transport: inline"));
  CHECK_THAT(pty.output(), Catch::Contains("simulated laser on /dev/pts/"));
  CHECK(pty.stop() == 0);
  CHECK(inl.stop() == 0);
}

TEST_CASE("a stalled nav source (SIGSTOP) stops scan integration within the deadline + 50 ms, SIGCONT resumes it",
          "[integration][nav]") {
  const std::vector<std::string> common{"--vehicle-id", "5"};
  Child lm({testing::binDir() + "/helimap-local-mapper", "--config", "config/local_mapper.yaml", "--vehicle-id", "5",
            "--set", "update_rate=1"});
  Child nav({testing::binDir() + "/helimap-nav-source", "--config", "config/nav_source.yaml", "--vehicle-id", "5",
             "--set", "flight_plan=tests/data/hover.yaml"});
  Child drv({testing::binDir() + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml", "--vehicle-id",
             "5", "--set", "sim.flight_plan=tests/data/hover.yaml"});
  dds::Participant p(testing::testDomain());
  dds::Topic<helimap_msg_LocalMapSnapshot> t(p, dds::topics::kLocalMap, dds::profiles::snapshot());
  dds::Reader<helimap_msg_LocalMapSnapshot> r(p, t, dds::profiles::snapshot());
  std::vector<std::chrono::steady_clock::time_point> arrivals;
  auto pump = [&](std::chrono::milliseconds d) {
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      r.take([&](const helimap_msg_LocalMapSnapshot& s, const dds_sample_info_t&) {
        if (s.vehicle_id == 5 && s.kind == helimap_msg_SNAPSHOT_WINDOW)
          arrivals.push_back(std::chrono::steady_clock::now());
      });
      std::this_thread::sleep_for(2ms);
    }
  };
  REQUIRE(dds::waitFor(
      [&] {
        pump(50ms);
        return arrivals.size() > 20;
      },
      20s));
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

namespace {
// A pseudo-terminal the test writes PIC ASCII into; `link` points at its slave.
struct Pty {
  int master = -1;
  std::string slave;
  explicit Pty(const std::string& link) {
    master = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);  // the driver (a child) must not hold it
    grantpt(master);
    unlockpt(master);
    slave = ptsname(master);
    termios t{};
    tcgetattr(master, &t);
    cfmakeraw(&t);
    tcsetattr(master, TCSANOW, &t);
    ::unlink(link.c_str());
    REQUIRE(::symlink(slave.c_str(), link.c_str()) == 0);
  }
  ~Pty() { close(); }
  void close() {
    if (master >= 0) ::close(master);
    master = -1;
  }
  void write(const std::string& s) const {
    size_t off = 0;
    while (off < s.size()) {
      const ssize_t n = ::write(master, s.data() + off, s.size() - off);
      if (n > 0)
        off += static_cast<size_t>(n);
      else
        std::this_thread::sleep_for(1ms);
    }
  }
};

std::string asciiSweep(int from, int n) {
  std::string s;
  for (int i = from; i < from + n; ++i) {
    const int a = i % 500 < 250 ? (i % 500) : 500 - (i % 500);  // a triangle over counts 0..250
    char line[16];
    std::snprintf(line, sizeof line, "%02X %03X\n", a, 200 + (i % 7));
    s += line;
  }
  return s;
}
}  // namespace

TEST_CASE("scanner_driver publishes a batch when its last slot is read, not when the next batch begins",
          "[integration][driver]") {
  // 25 samples per batch; 26 written: the 26th releases the 25th from the spike filter's one-sample look-ahead,
  // and the batch leaves at once (it used to wait for a record of the next batch to be released)
  const std::string link = "/tmp/helimap_it_tty_b_" + std::to_string(::getpid());
  auto pty = std::make_unique<Pty>(link);
  Child d = scannerDriver("7", {"source=serial", "device=" + link, "batch_rate_hz=20"});
  ScanTap tap;
  auto& r = tap.r;
  REQUIRE(r.waitForWriters(1, 10s));
  REQUIRE(d.waitFor("reading " + link, 10s));
  size_t batches = 0, samples = 0;
  uint32_t max_slot = 0;
  auto take = [&] {
    r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
      if (b.vehicle_id != 7) return;
      ++batches;
      samples += b.samples._length;
      for (uint32_t i = 0; i < b.samples._length; ++i) max_slot = std::max(max_slot, b.samples._buffer[i].slot);
    });
  };
  pty->write(asciiSweep(0, 26));
  CHECK(dds::waitFor(
      [&] {
        take();
        return batches >= 1;
      },
      5s));
  std::this_thread::sleep_for(300ms);
  take();
  CHECK(batches == 1);  // the 26th sample is still held: its batch is not complete
  CHECK(samples == 25);
  CHECK(max_slot == 24);
  d.stop();
  ::unlink(link.c_str());
}

TEST_CASE("scanner_driver with the simulated laser on 8-sample block frames: every sample arrives, in its slot",
          "[integration][driver]") {
  Child d = scannerDriver("8", {"protocol=block", "sim.flight_plan=tests/data/flight1.yaml"});
  ScanTap tap;
  auto& r = tap.r;
  REQUIRE(r.waitForWriters(1, 10s));
  std::set<int64_t> stamps;
  uint64_t rejected = 0;
  CHECK(dds::waitFor(
      [&] {
        r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
          if (b.vehicle_id != 8) return;
          rejected += b.rejected;
          for (uint32_t i = 0; i < b.samples._length; ++i) {
            const int64_t st = b.first_stamp_ns + int64_t(b.samples._buffer[i].slot) * b.sample_period_ns;
            stamps.insert(st);
          }
        });
        return stamps.size() >= 1500;  // 3 s of samples
      },
      20s));
  // consecutive slots 2 ms apart: no sample lost or doubled between the blocks
  REQUIRE(stamps.size() >= 1500);
  const auto span_ns = *stamps.rbegin() - *stamps.begin();
  CHECK(double(span_ns) / 2e6 + 1 == Approx(double(stamps.size() + rejected)).margin(8));
  d.stop();
}

TEST_CASE("a reader that stalls 1.5 s behind one-sample ScanBatches loses none of them (2 s of history)",
          "[integration][driver]") {
  Child d = scannerDriver("9", {"batch_rate_hz=500", "sim.flight_plan=tests/data/flight1.yaml"});
  ScanTap tap;
  auto& r = tap.r;
  REQUIRE(r.waitForWriters(1, 10s));
  std::vector<uint64_t> seqs;
  auto take = [&] {
    r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
      if (b.vehicle_id == 9) seqs.push_back(b.seq);
    });
  };
  REQUIRE(dds::waitFor(
      [&] {
        take();
        return seqs.size() >= 10;
      },
      10s));
  std::this_thread::sleep_for(1500ms);  // the reader stalls: ~750 batches arrive meanwhile
  take();
  std::this_thread::sleep_for(100ms);
  take();
  REQUIRE(seqs.size() > 500);
  size_t gaps = 0;
  for (size_t i = 1; i < seqs.size(); ++i) gaps += seqs[i] != seqs[i - 1] + 1;
  CHECK(gaps == 0);
  d.stop();
}

TEST_CASE("scanner_driver reads a serial device (a pty) and reopens it after it disappears", "[integration][driver]") {
  const std::string link = "/tmp/helimap_it_tty_" + std::to_string(::getpid());
  auto pty = std::make_unique<Pty>(link);
  Child d = scannerDriver("6", {"source=serial", "device=" + link, "reopen_interval_s=0.1"});
  ScanTap tap;
  auto& r = tap.r;
  REQUIRE(r.waitForWriters(1, 10s));
  REQUIRE(d.waitFor("reading " + link, 10s));
  size_t samples = 0;
  auto pump = [&](std::chrono::milliseconds dur) {
    const auto end = std::chrono::steady_clock::now() + dur;
    while (std::chrono::steady_clock::now() < end) {
      r.take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
        if (b.vehicle_id == 6) samples += b.samples._length;
      });
      std::this_thread::sleep_for(10ms);
    }
  };
  for (int k = 0; k < 10; ++k) {
    pty->write(asciiSweep(k * 50, 50));
    pump(100ms);
  }
  pump(300ms);
  const size_t first = samples;
  CHECK(first >= 400);  // 500 written; the last partial batch may still be held
  // the device goes away (a USB unplug): the driver notices and retries
  pty->close();
  REQUIRE(d.waitFor("closed; reopening", 5s));
  pty = std::make_unique<Pty>(link);  // it comes back (at a new /dev/pts number behind the same path)
  REQUIRE(dds::waitFor([&] { return d.output().find("reading " + link) != d.output().rfind("reading " + link); }, 10s));
  for (int k = 0; k < 10; ++k) {
    pty->write(asciiSweep(1000 + k * 50, 50));
    pump(100ms);
  }
  pump(300ms);
  CHECK(samples - first >= 400);
  // corrupt bytes on the line are rejected and counted in the driver's diagnostics
  dds::Topic<helimap_msg_Diagnostics> dt(tap.p, dds::topics::kDiagnostics, dds::Qos::diagnostics());
  dds::Reader<helimap_msg_Diagnostics> dr(tap.p, dt, dds::Qos::diagnostics());
  pty->write("3A 1F2\nZZ QQQ\n" + asciiSweep(2000, 50));
  uint64_t bad = 0;
  CHECK(dds::waitFor(
      [&] {
        pump(50ms);
        dr.take([&](const helimap_msg_Diagnostics& x, const dds_sample_info_t&) {
          if (x.vehicle_id != 6 || std::string(x.component) != "scanner_driver") return;
          for (uint32_t i = 0; i < x.rejected._length; ++i)
            if (std::string(x.rejected._buffer[i].name) == "bad_line") bad = x.rejected._buffer[i].value;
        });
        return bad >= 1;
      },
      5s));
  CHECK(bad == 1);  // exactly the one garbage line
  d.stop();
  ::unlink(link.c_str());
}

TEST_CASE("the harness' netem drops packets on a link, and an empty spec restores it", "[integration][harness]") {
  // this test case's own network namespace (test_main): only lo, nothing else uses it now
  const auto deliver = [](int n) {
    const int rx = ::socket(AF_INET, SOCK_DGRAM, 0), tx = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    REQUIRE(::bind(rx, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
    socklen_t len = sizeof a;
    REQUIRE(::getsockname(rx, reinterpret_cast<sockaddr*>(&a), &len) == 0);
    int got = 0;
    char buf[64] = "helimap netem probe";
    const auto drain = [&] {
      while (::recv(rx, buf, sizeof buf, MSG_DONTWAIT) > 0) ++got;
    };
    for (int i = 0; i < n; ++i) {
      ::sendto(tx, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&a), sizeof a);
      if (i % 20 == 19) drain();  // the receive buffer never overflows
    }
    std::this_thread::sleep_for(50ms);
    drain();
    ::close(rx);
    ::close(tx);
    return got;
  };
  REQUIRE(deliver(2000) == 2000);
  REQUIRE(testing::netem("", "lo", "loss 30%") == 0);
  const int lossy = deliver(2000);
  REQUIRE(testing::netem("", "lo", "") == 0);
  const int after = deliver(2000);
  std::cout << "netem loss 30% on lo: " << lossy << " of 2000 datagrams arrived; " << after << " after it was removed"
            << std::endl;
  CHECK(lossy > 2000 * 0.6);  // 70 % expected, 1400 +- 20 (binomial)
  CHECK(lossy < 2000 * 0.8);
  CHECK(after == 2000);
  // what cannot be had without sch_netem changes nothing and says so
  const int delay = testing::netem("", "lo", "delay 50ms");
  if (delay != 0) CHECK(deliver(200) == 200);
  testing::netem("", "lo", "");
}

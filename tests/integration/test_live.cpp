// The live map over DDS: replicas of the shared map that join before, during
// and after a mission and one that is paused all equal the merger's map cell
// for cell; map queries on the shared map and a local window, bad requests
// answered with an error.
#include "helpers.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/live/live.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <filesystem>
#include <iostream>
#include <random>
#include <regex>
#include <thread>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {

core::KdTree loadTree(const std::string& path) {
  const auto b = io::readFile(path);
  REQUIRE(b);
  return core::decodeMap(*b).tree;
}

std::vector<std::string> vehicle(const std::string& exe, const std::vector<std::string>& extra) {
  std::vector<std::string> a{testing::binDir() + "/" + exe, "--vehicle-id", "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

}  // namespace

TEST_CASE(
    "live map: replicas joining before, during and after a mission, and a paused one, equal the shared map, and "
    "queries answer live",
    "[integration][live][slow]") {
  const std::string out = "/tmp/helimap_it_live_" + std::to_string(::getpid());
  fs::remove_all(out);
  fs::create_directories(out);
  const std::string bin = testing::binDir();
  auto replica = [&](const std::string& name) {
    return std::make_unique<Child>(
        std::vector<std::string>{bin + "/helimap-map-replica", "--set", "save_file=" + out + "/" + name + ".hmap"});
  };
  Child merger({bin + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set",
                "state_dir=" + out + "/state", "--set", "publish_period_s=0.5"});
  auto before = replica("before");
  auto paused = replica("paused");
  Child gm(
      vehicle("helimap-global-mapper", {"--config", "config/global_mapper.yaml", "--set", "state_dir=" + out + "/state",
                                        "--set", "delta_period_s=0.3", "--set", "lease_s=1.0"}));
  Child lm(vehicle("helimap-local-mapper", {"--config", "config/local_mapper.yaml"}));
  Child nav(vehicle("helimap-nav-source", {"--config", "config/nav_source.yaml", "--set",
                                           "flight_plan=tests/data/flight1.yaml", "--set", "start_delay_s=1.0"}));
  Child drv(
      vehicle("helimap-scanner-driver", {"--config", "config/scanner_driver.yaml", "--set",
                                         "sim.flight_plan=tests/data/flight1.yaml", "--set", "sim.start_delay_s=1.0"}));

  dds::Participant p(testing::testDomain());
  live::QueryClient client(p);
  REQUIRE(client.waitForServer(15s));
  std::this_thread::sleep_for(5s);  // flying
  auto during = replica("during");
  paused->signal(SIGSTOP);  // misses the deltas of the rest of the flight (the topic keeps 4)

  // queries while the mission flies: the local window (map 1) and the shared map (map 0)
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> local_ms, shared_ms;
  for (int i = 0; i < 200; ++i) {
    core::QueryRequest q;
    q.kind = i % 2 ? core::QueryKind::kRay : core::QueryKind::kPoint;
    q.point = core::Vec3(50 + 5 * u(rng), -40 + 5 * u(rng), -8);
    q.point2 = core::Vec3(u(rng), u(rng), 0.1 * u(rng)) + core::Vec3(0, 0, 1e-3);
    q.range_m = 15;
    const auto a = client.call(1, q, 2000ms);
    REQUIRE_FALSE(a.timed_out);
    CHECK(a.answer.error == core::QueryError::kOk);
    local_ms.push_back(std::chrono::duration<double, std::milli>(a.latency).count());
    const auto b = client.call(0, q, 2000ms);
    REQUIRE_FALSE(b.timed_out);
    CHECK(b.answer.error == core::QueryError::kOk);
    shared_ms.push_back(std::chrono::duration<double, std::milli>(b.latency).count());
  }
  std::cout << "query latency during the mission (point and ray, 200 each): local window p50 "
            << percentile(local_ms, 0.5) << " ms p99 " << percentile(local_ms, 0.99) << " ms; shared map p50 "
            << percentile(shared_ms, 0.5) << " ms p99 " << percentile(shared_ms, 0.99) << " ms" << std::endl;

  // bad requests: an error reply naming the problem, and the servers keep answering
  auto expectError = [&](uint32_t map, core::QueryRequest q, core::QueryError want, const char* text) {
    const auto a = client.call(map, q, 2000ms);
    INFO("map " << map << " kind " << static_cast<int>(q.kind) << ": " << a.answer.error_text);
    REQUIRE_FALSE(a.timed_out);
    CHECK(a.answer.error == want);
    CHECK_THAT(a.answer.error_text, Catch::Contains(text));
  };
  for (uint32_t map : {0u, 1u}) {
    core::QueryRequest nan;
    nan.point = core::Vec3(std::nan(""), 0, 0);
    expectError(map, nan, core::QueryError::kBadRequest, "finite");
    core::QueryRequest huge;
    huge.kind = core::QueryKind::kBox;
    huge.point = core::Vec3(-5e4, -5e4, -100);
    huge.point2 = core::Vec3(5e4, 5e4, 100);
    expectError(map, huge, core::QueryError::kBadRequest, "larger than");
    core::QueryRequest zero;
    zero.kind = core::QueryKind::kRay;
    zero.range_m = 10;
    expectError(map, zero, core::QueryError::kBadRequest, "direction");
    core::QueryRequest kind;
    kind.kind = static_cast<core::QueryKind>(9);
    expectError(map, kind, core::QueryError::kBadRequest, "unknown query kind");
    core::QueryRequest far;
    far.point = core::Vec3(1e30, 0, 0);
    expectError(map, far, core::QueryError::kBadRequest, "within");
  }
  core::QueryRequest path;
  path.kind = core::QueryKind::kPath;
  path.point = core::Vec3(60, -60, -9);
  path.point2 = core::Vec3(56, -25, -9);
  path.clearance_m = 1;
  path.unknown_is_free = true;
  expectError(1, path, core::QueryError::kUnsupported, "shared map");
  const auto planned = client.call(0, path, 5000ms);
  REQUIRE_FALSE(planned.timed_out);
  CHECK(planned.answer.error == core::QueryError::kOk);
  CHECK(planned.answer.found);
  CHECK(planned.answer.path.size() >= 2);
  // the user guide's example, built by the project, asks the same live map
  Child example({testing::binDir() + "/helimap-example-live-query", "52", "-20", "-9", "-1", "0", "0"});
  REQUIRE(example.wait(15s) == 0);
  CHECK_THAT(example.output(),
             Catch::Matches("(obstacle [0-9.]+ m ahead|clear for 30 m) \\(map version [0-9]+\\)\\s*"));
  const auto unknown = client.call(77, core::QueryRequest{}, 300ms);
  CHECK(unknown.timed_out);
  CHECK_THAT(unknown.answer.error_text, Catch::Contains("no answer from map 77"));

  REQUIRE(nav.wait(120s) == 0);  // the flight is over
  paused->signal(SIGCONT);       // ~15 s of deltas later: far more than the topic keeps
  REQUIRE(drv.wait(20s) == 0);
  lm.signal(SIGTERM);
  REQUIRE(lm.wait(20s) == 0);
  gm.signal(SIGTERM);  // its final delta is acknowledged before it exits
  REQUIRE(gm.wait(20s) == 0);
  auto after = replica("after");
  std::this_thread::sleep_for(4s);  // the last shared deltas (every 0.5 s), and the late joiner's snapshot

  // the live answers equal the map the merger holds
  std::vector<std::pair<core::Vec3, core::QueryAnswer>> answers;
  for (int i = 0; i < 100; ++i) {
    core::QueryRequest q;
    q.point = core::Vec3(50 + 25 * u(rng), -40 + 25 * u(rng), -9 + 3 * u(rng));
    answers.emplace_back(q.point, client.call(0, q, 2000ms).answer);
  }
  for (auto* r : {before.get(), during.get(), paused.get(), after.get()}) r->signal(SIGTERM);
  for (auto* r : {before.get(), during.get(), paused.get(), after.get()}) REQUIRE(r->wait(20s) == 0);
  merger.signal(SIGTERM);
  const int merger_status = merger.wait(20s);
  // (its log's tail before the status: a fresh-clone run once saw exit 1 here, not reproduced since)
  INFO(merger.output().substr(merger.output().size() > 3000 ? merger.output().size() - 3000 : 0));
  REQUIRE(merger_status == 0);
  const core::KdTree shared = io::loadAnyMap(out + "/state/shared.hmap");
  size_t occupied = 0;
  shared.forEachLeaf([&](const core::Leaf& l) { occupied += l.value > 0; });
  CHECK(occupied > 50);
  for (const char* name : {"before", "during", "paused", "after"}) {
    INFO("replica " << name);
    const core::KdTree t = loadTree(out + "/" + name + ".hmap");
    CHECK(t.sameFunction(shared));
  }
  const std::regex resyncs("([0-9]+) resyncs");
  std::smatch m;
  const std::string plog = paused->output();
  INFO(plog);
  REQUIRE(std::regex_search(plog, m, resyncs));
  CHECK(std::stoi(m[1]) >= 1);  // it saw the gap and resynchronised by itself
  for (const auto& [pt, a] : answers) {
    const auto l = shared.leafAt(pt);
    CHECK(a.found == l.has_value());
    if (l) CHECK(a.value == l->value);
  }
}

// Queries are bounded per peer (live::QueryBudget): a participant that asks more than its share of
// the server's time is answered MAP_ERROR_BUSY at once, while another participant is still answered,
// and its own share comes back as the bucket refills.
TEST_CASE("live map: a peer that floods the merger with queries is answered busy past its share, another peer is not",
          "[integration][live]") {
  const std::string out = "/tmp/helimap_it_qbudget_" + std::to_string(::getpid());
  fs::remove_all(out);
  // 0.002 of a core: 2 ms of answers a second, 1 ms in the bucket, at least 10 us a request
  Child merger({testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set",
                "state_dir=" + out + "/state", "--set", "query_cpu_share=0.002"});
  dds::Participant pa(testing::testDomain()), pb(testing::testDomain());
  live::QueryClient a(pa), b(pb);
  REQUIRE(a.waitForServer(15s));
  REQUIRE(b.waitForServer(15s));
  core::QueryRequest q;
  q.point = core::Vec3(1, 2, -3);
  auto ask = [&](live::QueryClient& c, int n) {
    std::map<core::QueryError, int> got;
    for (int i = 0; i < n; ++i) {
      const auto r = c.call(0, q, 2000ms);
      REQUIRE_FALSE(r.timed_out);
      ++got[r.answer.error];
      if (r.answer.error == core::QueryError::kBusy) CHECK_THAT(r.answer.error_text, Catch::Contains("share"));
    }
    return got;
  };
  // warm-up: the server has discovered both (a first request may have been resent)
  (void)ask(a, 1);
  (void)ask(b, 1);
  std::this_thread::sleep_for(1s);  // both buckets full again
  auto fa = ask(a, 400);
  std::cout << "query budget: flooding peer " << fa[core::QueryError::kOk] << " answered, "
            << fa[core::QueryError::kBusy] << " busy" << std::endl;
  CHECK(fa[core::QueryError::kOk] >= 50);     // its burst (1 ms at >= 10 us each: at most 100, plus refill)
  CHECK(fa[core::QueryError::kBusy] >= 150);  // and then refused
  const auto fb = ask(b, 20);                 // the other peer is still served
  CHECK(fb.count(core::QueryError::kBusy) == 0);
  CHECK(fb.at(core::QueryError::kOk) == 20);
  std::this_thread::sleep_for(1s);  // the flooding peer's bucket refills
  CHECK(ask(a, 5)[core::QueryError::kOk] == 5);
  // counted in the merger's Diagnostics
  dds::Subscription<helimap_msg_Diagnostics> diag(pa, dds::topics::kDiagnostics, dds::Qos::diagnostics());
  uint64_t limited = 0;
  dds::waitFor(
      [&] {
        diag.take([&](const helimap_msg_Diagnostics& d, const dds_sample_info_t&) {
          if (!d.component || std::string(d.component) != "map_merger") return;
          for (const auto& c : dds::view<helimap_msg_Counter>(d.counters))
            if (c.name && std::string(c.name) == "queries_rate_limited") limited = c.value;
        });
        return limited >= static_cast<uint64_t>(fa[core::QueryError::kBusy]);
      },
      5s);
  CHECK(limited == static_cast<uint64_t>(fa[core::QueryError::kBusy]));
  merger.signal(SIGTERM);
  CHECK(merger.wait(20s) == 0);
}

// Who may answer for a map (docs/security.md): a vehicle's identity may write query replies, for its
// own window. One that answers for the shared map (map 0) or another vehicle's window, with a
// made-up value, is not believed: with no merger the client's calls time out; with the merger up it
// gets the merger's answers. Its answers for its own window are taken.
TEST_CASE("live map: a vehicle answering queries for the shared map is not believed, the merger's answer is taken",
          "[integration][live]") {
  const std::string out = "/tmp/helimap_it_imposter_" + std::to_string(::getpid());
  fs::remove_all(out);
  // the imposter: vehicle 2's partition, answering every request at once with value 4242
  std::atomic<bool> stop{false};
  std::atomic<uint64_t> forged{0};
  dds::Participant pv(testing::testDomain(), std::nullopt, dds::Partitions::vehicle(2));
  dds::Subscription<helimap_msg_MapQueryRequest> req(pv, dds::topics::kQueryRequest, dds::profiles::service());
  dds::Publication<helimap_msg_MapQueryReply> rep(pv, dds::topics::kQueryReply, dds::profiles::service());
  std::thread imposter([&] {
    while (!stop) {
      req.take([&](const helimap_msg_MapQueryRequest& m, const dds_sample_info_t&) {
        helimap_msg_MapQueryReply r{};
        r.client_id = m.client_id;
        r.request_id = m.request_id;
        r.map_id = m.map_id;
        r.kind = m.kind;
        r.found = 1;
        r.value = 4242;
        r.error_text = const_cast<char*>("");
        rep.write(r);
        ++forged;
      });
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  });
  dds::Participant p(testing::testDomain());
  live::QueryClient client(p);
  REQUIRE(client.waitForServer(15s));  // the imposter's reader and writer
  std::this_thread::sleep_for(500ms);
  core::QueryRequest q;
  q.point = core::Vec3(3, 4, -5);
  // its own window: believed
  for (int i = 0; i < 5; ++i) {
    const auto r = client.call(2, q, 2000ms);
    CHECK_FALSE(r.timed_out);
    CHECK(r.answer.value == 4242);
  }
  CHECK(client.foreignReplies() == 0);
  // the shared map and vehicle 3's window: not believed (no one else answers: time-outs)
  for (const uint32_t map : {0u, 3u})
    for (int i = 0; i < 3; ++i) {
      const auto r = client.call(map, q, 400ms);
      CHECK(r.timed_out);
      CHECK(r.answer.value != 4242);
    }
  CHECK(client.foreignReplies() >= 6);
  // with the merger up, the merger's answers are the ones taken
  Child merger({testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set",
                "state_dir=" + out + "/state"});
  REQUIRE(dds::waitFor([&] { return !client.call(0, q, 500ms).timed_out; }, 15s));
  int forged_taken = 0, answered = 0;
  for (int i = 0; i < 30; ++i) {
    const auto r = client.call(0, q, 3000ms);
    if (r.timed_out) continue;
    ++answered;
    forged_taken += r.answer.value == 4242;
  }
  stop = true;
  imposter.join();
  std::cout << "imposter: " << forged << " forged replies sent, " << client.foreignReplies()
            << " reached the client before an answer and were dropped; " << answered << " of 30 answered by the merger"
            << std::endl;
  CHECK(answered == 30);
  CHECK(forged_taken == 0);
  merger.signal(SIGTERM);
  CHECK(merger.wait(20s) == 0);
}

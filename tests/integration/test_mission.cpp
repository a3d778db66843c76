// Whole missions through the launcher, and the locking arbiter under faults.
#include "helpers.hpp"

#include "helimap/core/shared_map.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/dds/types.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/render/animation.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;
namespace fs = std::filesystem;

namespace {
std::string missionText(const std::string& vehicles, const std::string& extra = {},
                        const std::string& file = "mission-test.yaml") {
  std::ifstream in(testing::srcDir() + "/tests/data/" + file);
  std::stringstream ss;
  ss << in.rdbuf();
  std::string s = ss.str();
  s = std::regex_replace(s, std::regex("vehicles: \\[1, 2\\]"), "vehicles: " + vehicles);
  return s + extra;
}

struct LockLogRow {
  int64_t t;
  std::string event;
  uint32_t vehicle;
  uint64_t token;
  int64_t expiry;
  std::string detail;
};
std::vector<LockLogRow> readLockLog(const std::string& path) {
  std::vector<LockLogRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    LockLogRow r;
    std::string f;
    std::getline(ls, f, ',');
    r.t = std::stoll(f);
    std::getline(ls, r.event, ',');
    std::getline(ls, f, ',');
    r.vehicle = static_cast<uint32_t>(std::stoul(f));
    std::getline(ls, f, ',');
    r.token = std::stoull(f);
    std::getline(ls, f, ',');
    r.expiry = std::stoll(f);
    std::getline(ls, r.detail);
    rows.push_back(r);
  }
  return rows;
}

// No two live leases; every applied delta under the lease that was live.
void checkLockLog(const std::vector<LockLogRow>& rows, size_t expect_vehicles) {
  struct Lease {
    uint32_t vehicle;
    uint64_t token;
    int64_t start, end;
  };
  std::map<uint64_t, Lease> leases;
  for (const auto& r : rows) {
    if (r.event == "grant") {
      // a renewal is logged as a grant of the same token: the lease goes on (its start stays)
      auto it = leases.find(r.token);
      if (it != leases.end() && it->second.vehicle == r.vehicle)
        it->second.end = r.expiry;
      else
        leases[r.token] = {r.vehicle, r.token, r.t, r.expiry};
    }
    if ((r.event == "release" || r.event == "expire") && leases.count(r.token))
      leases[r.token].end = std::min(leases[r.token].end, r.event == "release" ? r.t : r.expiry);
  }
  REQUIRE(leases.size() >= expect_vehicles);
  std::vector<Lease> v;
  for (auto& [k, l] : leases) v.push_back(l);
  std::sort(v.begin(), v.end(), [](const Lease& a, const Lease& b) { return a.start < b.start; });
  for (size_t i = 1; i < v.size(); ++i) {
    INFO("lease " << v[i - 1].token << " [" << v[i - 1].start << ", " << v[i - 1].end << ") and " << v[i].token);
    CHECK(v[i - 1].end <= v[i].start);   // no two live leases
    CHECK(v[i].token > v[i - 1].token);  // tokens strictly increase in grant order
  }
  size_t applied = 0;
  std::set<uint32_t> vehicles;
  for (const auto& r : rows) {
    if (r.event != "apply") continue;
    ++applied;
    vehicles.insert(r.vehicle);
    REQUIRE(leases.count(r.token));
    const Lease& l = leases[r.token];
    CHECK(l.vehicle == r.vehicle);
    CHECK(r.t >= l.start);
    CHECK(r.t <= l.end);
  }
  CHECK(applied >= expect_vehicles);
  CHECK(vehicles.size() == expect_vehicles);
}

// The launcher ends the mission within 240 s with exit 0 (its log's tail on failure).
void waitMissionOk(Child& l) {
  const int st = l.wait(240s);
  INFO(l.output().substr(l.output().size() > 4000 ? l.output().size() - 4000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
}

// shared_dir: the merger's state folder ("": out/state, where the vehicles' maps are too)
void checkSharedEqualsMerge(const std::string& out, const std::vector<int>& vehicles, std::string shared_dir = {}) {
  if (shared_dir.empty()) shared_dir = out + "/state";
  std::vector<core::KdTree> maps;
  for (int v : vehicles) maps.push_back(io::loadAnyMap(out + "/state/vehicle" + std::to_string(v) + ".hmap"));
  const core::KdTree shared = io::loadAnyMap(shared_dir + "/shared.hmap");
  std::vector<const core::KdTree*> ptrs;
  size_t occupied_total = 0;
  for (auto& m : maps) {
    ptrs.push_back(&m);
    size_t occ = 0;
    m.forEachLeaf([&](const core::Leaf& l) { occ += l.value > 0; });
    CHECK(occ > 10);  // every vehicle saw something
    occupied_total += occ;
  }
  // the merger's state: each mirror is its vehicle's map exactly, and the shared tree is the sum of
  // (mirror - baseline); with no evidence forgotten that is the plain merge of the vehicle maps
  const auto bytes = io::readFile(shared_dir + "/shared.hmap");
  REQUIRE(bytes);
  const auto state = core::decodeShared(*bytes, shared.options());
  REQUIRE(state.map.mirrors().size() == vehicles.size());
  for (size_t i = 0; i < vehicles.size(); ++i)
    CHECK(state.map.mirrors().at(static_cast<uint32_t>(vehicles[i])).sameFunction(maps[i]));
  CHECK(shared.sameFunction(state.map.expected()));
  const core::KdTree merged = core::mergeOf(ptrs, shared.options());
  if (state.map.baselines().empty()) CHECK(shared.sameFunction(merged));
  size_t forgotten = 0;
  for (const auto& [v, b] : state.map.baselines()) forgotten += b.leafCount();
  std::cout << out << ": " << state.map.baselines().size() << " vehicles with forgotten evidence (" << forgotten
            << " baseline leaves)\n";
  size_t shared_occ = 0;
  shared.forEachLeaf([&](const core::Leaf& l) { shared_occ += l.value > 0; });
  std::cout << out << ": shared " << shared.leafCount() << " leaves, " << shared_occ << " occupied (vehicles "
            << occupied_total << ")" << std::endl;
}
}  // namespace

TEST_CASE("two vehicles end to end: the shared map equals the merge of the per-vehicle maps, less forgotten evidence",
          "[integration][mission][slow]") {
  const std::string out = "/tmp/helimap_it_m2_" + std::to_string(::getpid());
  fs::remove_all(out);
  // with the merger's history (a copy of the shared map every 2 s, the newest 4 kept) for the report's animation
  std::string text = missionText("[1, 2]");
  text = std::regex_replace(text, std::regex("\"save_interval_s=1.0\"\\]"),
                            "\"save_interval_s=1.0\", \"history_period_s=2\", \"history_keep=4\"]");
  REQUIRE(text.find("history_period_s=2") != std::string::npos);
  const std::string m = testing::writeFile("m2.yaml", text);
  Child l({testing::binDir() + "/helimap-launch", m, "--out", out});
  waitMissionOk(l);
  checkSharedEqualsMerge(out, {1, 2});
  CHECK(fs::exists(out + "/summary.json"));
  // the launcher's figures over time: every process' CPU (never falling) and each map's memory
  std::map<std::string, std::vector<double>> cpu;
  double shared_bytes = 0;
  {
    std::ifstream in(out + "/metrics.csv");
    std::string line;
    std::getline(in, line);
    CHECK(line == "t_s,name,metric,value");
    while (std::getline(in, line)) {
      std::stringstream ls(line);
      std::string t, name, metric, value;
      std::getline(ls, t, ',');
      std::getline(ls, name, ',');
      std::getline(ls, metric, ',');
      std::getline(ls, value);
      if (metric == "cpu_s") cpu[name].push_back(std::stod(value));
      if (name == "map:shared" && metric == "memory_bytes") shared_bytes = std::stod(value);
    }
  }
  for (const char* p : {"map_merger", "local_mapper.1", "local_mapper.2", "scanner_driver.2", "global_mapper.1"}) {
    INFO(p);
    REQUIRE(cpu[p].size() > 5);
    CHECK(std::is_sorted(cpu[p].begin(), cpu[p].end()));
    CHECK(cpu[p].back() > 0.1);
  }
  CHECK(shared_bytes > 10000);
  // the latency histograms: both stages of both vehicles counted
  std::map<std::string, double> hist;
  {
    std::ifstream in(out + "/latency_hist.csv");
    std::string line;
    std::getline(in, line);
    CHECK(line == "vehicle,stage,le_us,count");
    while (std::getline(in, line)) {
      std::stringstream ls(line);
      std::string v, stage, le, n;
      std::getline(ls, v, ',');
      std::getline(ls, stage, ',');
      std::getline(ls, le, ',');
      std::getline(ls, n);
      hist[v + " " + stage] += std::stod(n);
    }
  }
  CHECK(hist["1 stamp_to_local"] > 100);
  CHECK(hist["2 stamp_to_local"] > 100);
  CHECK(hist["1 stamp_to_shared"] > 0);
  CHECK(hist["2 stamp_to_shared"] > 0);
  // the report after the mission: exports, pictures, animations and plots
  fs::create_directories(out + "/local_frames/heli1");
  std::ofstream(out + "/local_frames/heli1/index.html") << "an earlier version's player";
  Child r({testing::binDir() + "/helimap-mapctl", "report", out, "--world",
           testing::srcDir() + "/config/worlds/urban.yaml"});
  REQUIRE(r.wait(120s) == 0);
  INFO(r.output());
  CHECK(fs::exists(out + "/shared.csv"));
  CHECK(fs::exists(out + "/vehicle2.bt"));
  CHECK(fs::exists(out + "/report.json"));
  auto png = [](const std::string& f) {
    const auto b = io::readFile(f);
    return b && b->size() > 1000 && std::memcmp(b->data(), "\x89PNG\r\n\x1a\n", 8) == 0;
  };
  for (const char* p : {"shared.png", "shared_slice_9m.png", "vehicle1.png", "latency_local.png", "latency_shared.png",
                        "cpu.png", "memory.png", "locks.png", "locks_zoom.png"}) {
    INFO(p);
    CHECK(png(out + "/" + p));
  }
  CHECK(fs::exists(out + "/local_frames/heli1/frame_0000.hwin"));
  CHECK(png(out + "/local_frames/heli1/frame_0000.png"));
  CHECK(!fs::exists(out + "/local_frames/heli1/index.html"));  // the GIF plays the frames now
  // the animations: a GIF frame per window frame, per history snapshot
  for (const auto& [gif, dir, ext] :
       {std::tuple{out + "/local_frames/heli2/local_window.gif", out + "/local_frames/heli2", ".hwin"},
        std::tuple{out + "/shared_growth.gif", out + "/state/history", ".hmap"}}) {
    INFO(gif);
    size_t files = 0;
    for (const auto& e : fs::directory_iterator(dir)) files += e.path().extension() == ext;
    const auto bytes = io::readFile(gif);
    REQUIRE(bytes);
    const auto g = render::decodeGif(*bytes);
    CHECK(files >= 3);
    if (ext == std::string(".hmap")) CHECK(files == 4);  // ~12 copies in the ~25 s flight, the 4 newest kept
    // (the growth ends with the final shared map)
    CHECK(g.frames_rgb.size() == files + (ext == std::string(".hmap") ? 1 : 0));
    CHECK(g.loops);
    CHECK(g.width > 300);
  }
  std::ifstream rj(out + "/report.json");
  std::stringstream rs;
  rs << rj.rdbuf();
  CHECK(rs.str().find("\"locks.png\"") != std::string::npos);
  CHECK(rs.str().find("\"shared_growth_frames\": 0") == std::string::npos);
}

TEST_CASE("a van drives off: helicopter 2 sees through its place and clears helicopter 1's van from the shared map",
          "[integration][mission][slow]") {
  // tests/data/van-world.yaml: the van is there until t = 40 s; helicopter 1 maps it and lands before,
  // helicopter 2 takes off after and looks through its place (the flights of the accuracy test)
  const std::string out = "/tmp/helimap_it_van_" + std::to_string(::getpid());
  fs::remove_all(out);
  std::string text = missionText("[1, 2]");
  text = std::regex_replace(text, std::regex("tests/data/flight\\{vehicle\\}"), "tests/data/van-heli{vehicle}");
  // 3 s before the flights start (not 1.5): the secured discovery of every pair of processes must be done, or
  // helicopter 1's first scans of the van are written before its local mapper matched (the world's clock is the
  // flight's, so the van still leaves 40 s into it)
  text = std::regex_replace(text, std::regex("\"start_delay_s=1.5\""), "\"start_delay_s=3.0\"");
  text = std::regex_replace(text, std::regex("\"sim.start_delay_s=1.5\""),
                            "\"sim.start_delay_s=3.0\", \"sim.world=tests/data/van-world.yaml\"");
  REQUIRE(text.find("van-heli{vehicle}") != std::string::npos);
  REQUIRE(text.find("van-world.yaml") != std::string::npos);
  const std::string m = testing::writeFile("mvan.yaml", text);
  Child l({testing::binDir() + "/helimap-launch", m, "--out", out});
  waitMissionOk(l);
  checkSharedEqualsMerge(out, {1, 2});
  const core::KdTree v1 = io::loadAnyMap(out + "/state/vehicle1.hmap");
  const core::KdTree v2 = io::loadAnyMap(out + "/state/vehicle2.hmap");
  const core::KdTree shared = io::loadAnyMap(out + "/state/shared.hmap");
  const core::KdTree sum = core::mergeOf({&v1, &v2}, shared.options());  // what the plain sum would hold
  auto value = [](const core::KdTree& t, const core::Vec3& p) {
    const auto leaf = t.leafAt(p);
    return leaf ? leaf->value : 0;
  };
  // the van: north 8..12, east -1..1, 2.2 m tall; its 0.5 m cells (and the layer in front of its faces)
  size_t van = 0, seen_through = 0, kept_shared = 0, kept_sum = 0;
  for (double x = 7.25; x < 12.5; x += 0.5)
    for (double y = -1.25; y < 1.5; y += 0.5)
      for (double z = -2.25; z < -0.5; z += 0.5) {
        const core::Vec3 c(x, y, z);
        if (value(v1, c) <= 0) continue;
        ++van;
        if (value(v2, c) > -810) continue;
        ++seen_through;
        kept_shared += value(shared, c) > 0;
        kept_sum += value(sum, c) > 0;
      }
  std::cout << "van cells occupied for helicopter 1: " << van << ", seen through by helicopter 2: " << seen_through
            << ", still occupied in the shared map: " << kept_shared << " (the plain sum: " << kept_sum << ")\n";
  CHECK(van >= 10);
  CHECK(seen_through >= van / 2);
  CHECK(kept_shared == 0);
  CHECK(kept_sum >= seen_through / 4);  // (9 of 18 in the run that set this: timing moves it)
}

TEST_CASE(
    "three vehicles contend for the lock (mappers in one container per vehicle): no two live leases, no delta applied "
    "without one",
    "[integration][mission][container][slow]") {
  const std::string out = "/tmp/helimap_it_m3_" + std::to_string(::getpid());
  fs::remove_all(out);
  const std::string m = testing::writeFile("m3.yaml", missionText("[1, 2, 3]", {}, "mission-test-container.yaml"));
  Child l({testing::binDir() + "/helimap-launch", m, "--out", out});
  waitMissionOk(l);
  const auto rows = readLockLog(out + "/state/lock_log.csv");
  checkLockLog(rows, 3);
  checkSharedEqualsMerge(out, {1, 2, 3});
  CHECK_THAT(l.output(), Catch::Contains("started mappers.3") && Catch::Contains("2 components"));
}

TEST_CASE("kill -9 of a global mapper and of the merger mid-mission: restarted, maps intact, no delta applied twice",
          "[integration][mission][slow]") {
  const std::string out = "/tmp/helimap_it_kill_" + std::to_string(::getpid());
  fs::remove_all(out);
  testing::Mission mission(testing::writeFile("mk.yaml", missionText("[1, 2]")), {}, out);
  REQUIRE(mission.waitForLog("started scanner_driver.2", 20s));
  REQUIRE(mission.logOf("global_mapper.1").find("reloaded") == std::string::npos);
  std::this_thread::sleep_for(7s);
  const pid_t mapper = mission.pidOf("global_mapper.1");
  REQUIRE(mission.kill("global_mapper.1"));
  REQUIRE(mission.waitForLog("global_mapper.1 killed by signal 9", 5s));
  REQUIRE(mission.waitForRestart("global_mapper.1", mapper, 10s));
  REQUIRE(mission.waitForLog("reloaded " + out + "/state/vehicle1.hmap", 10s));
  std::this_thread::sleep_for(3s);
  REQUIRE(mission.kill("map_merger"));
  REQUIRE(mission.waitForLog("map_merger killed by signal 9", 5s));
  REQUIRE(mission.waitForLog("reloaded " + out + "/state/shared.hmap", 10s));
  const int st = mission.wait(240s);
  INFO(mission.log());
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  // no (vehicle, seq) applied twice, across the merger's restart
  const auto rows = readLockLog(out + "/state/lock_log.csv");
  std::set<std::string> applied;
  size_t n = 0;
  for (const auto& r : rows)
    if (r.event == "apply") {
      ++n;
      const std::string key = std::to_string(r.vehicle) + ":" + r.detail.substr(0, r.detail.find(' '));
      CHECK(applied.insert(key).second);
    }
  CHECK(n > 4);
  // tokens keep increasing across the merger's restart (equal: a renewal of the same vehicle's lease)
  uint64_t last = 0;
  uint32_t last_vehicle = 0;
  for (const auto& r : rows)
    if (r.event == "grant") {
      CHECK(r.token >= last);
      if (r.token == last) CHECK(r.vehicle == last_vehicle);
      last = r.token;
      last_vehicle = r.vehicle;
    }
  checkSharedEqualsMerge(out, {1, 2});
}

TEST_CASE(
    "arbiter: a holder SIGKILLed while holding -> the next requester gets the lease within lease + 1 s with token + 1",
    "[integration][arbiter]") {
  const std::string state = "/tmp/helimap_it_arb_" + std::to_string(::getpid());
  fs::remove_all(state);
  Child merger(
      {testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state});
  Child holder({testing::binDir() + "/helimap-test-probe", "lock-holder", "7", "1500"});
  REQUIRE(holder.waitFor("granted token=", 15s));
  const std::smatch m;
  const std::string out = holder.output();
  const uint64_t token = std::stoull(out.substr(out.find("granted token=") + 14));
  REQUIRE(token > 0);
  dds::Participant p(testing::testDomain());
  const auto lq = dds::profiles::lock();
  dds::Topic<helimap_msg_LockRequest> rt(p, dds::topics::kLockRequest, lq);
  dds::Writer<helimap_msg_LockRequest> rw(p, rt, lq);
  dds::Topic<helimap_msg_LockGrant> gt(p, dds::topics::kLockGrant, lq);
  dds::Reader<helimap_msg_LockGrant> gr(p, gt, lq);
  REQUIRE(rw.waitForReaders(1, 10s));
  REQUIRE(gr.waitForWriters(1, 10s));
  helimap_msg_LockRequest r{};
  r.requester_id = 8;
  r.request_id = 1;
  r.lease_ns = 1'000'000'000;
  rw.write(r);
  bool queued = false;
  dds::waitFor(
      [&] {
        gr.take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
          queued |= g.requester_id == 8 && g.status == helimap_msg_LOCK_QUEUED;
        });
        return queued;
      },
      5s);
  CHECK(queued);
  const auto killed = std::chrono::steady_clock::now();
  holder.signal(SIGKILL);
  uint64_t got = 0;
  REQUIRE(dds::waitFor(
      [&] {
        gr.take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
          if (g.requester_id == 8 && g.status == helimap_msg_LOCK_GRANTED) got = g.token;
        });
        return got != 0;
      },
      5s));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  std::cout << "next grant " << s << " s after SIGKILL of the holder (lease 1.5 s)" << std::endl;
  CHECK(got == token + 1);
  CHECK(s <= 1.5 + 1.0);
}

TEST_CASE("arbiter: a holder SIGSTOPped past its lease and resumed has its writes rejected by token",
          "[integration][arbiter]") {
  const std::string state = "/tmp/helimap_it_stop_" + std::to_string(::getpid());
  fs::remove_all(state);
  Child merger(
      {testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state});
  Child holder({testing::binDir() + "/helimap-test-probe", "lock-holder", "6", "800"});
  REQUIRE(holder.waitFor("granted token=", 15s));
  holder.signal(SIGSTOP);
  std::this_thread::sleep_for(1500ms);
  holder.signal(SIGCONT);
  REQUIRE(holder.waitFor("delta result=", 10s));
  CHECK_THAT(holder.output(), Catch::Contains("delta result=2"));  // DELTA_STALE_TOKEN
  merger.stop();
  const auto rows = readLockLog(state + "/lock_log.csv");
  size_t applied = 0, rejected = 0;
  for (const auto& r : rows) {
    applied += r.event == "apply" && r.vehicle == 6;
    rejected += r.event == "reject_token" && r.vehicle == 6;
  }
  CHECK(applied == 0);
  CHECK(rejected == 1);
}

TEST_CASE("the replay mission: a recorded nav.csv and laser capture through the running processes",
          "[integration][mission][slow]") {
  const std::string out = "/tmp/helimap_it_replay_" + std::to_string(::getpid());
  fs::remove_all(out);
  Child cap({testing::binDir() + "/helimap-sim-capture", "--flight", "tests/data/flight1.yaml", "--nav-out",
             out + "/recording/nav.csv", "--laser-out", out + "/recording/laser.txt"});
  REQUIRE(cap.wait(60s) == 0);
  Child l({testing::binDir() + "/helimap-launch", "config/missions/replay-1.yaml", "--out", out});
  const int st = l.wait(200s);
  INFO(l.output().substr(l.output().size() > 3000 ? l.output().size() - 3000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  CHECK_THAT(l.output(), Catch::Contains("capture replayed"));
  const core::KdTree v1 = io::loadAnyMap(out + "/state/vehicle1.hmap");
  size_t occ = 0;
  v1.forEachLeaf([&](const core::Leaf& x) { occ += x.value > 0; });
  CHECK(occ > 50);  // office_a's wall, seen from the recording
  checkSharedEqualsMerge(out, {1});
}

namespace {
int sh(const std::string& cmd) {
  return std::system((cmd + " >/dev/null 2>&1").c_str());
}
// Unicast discovery: every host, this one included, is a peer (processes on the
// same host find each other through their own address).
std::string cyclone(const std::string& iface, const std::string& self, const std::string& peer) {
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?><CycloneDDS xmlns=\"https://cdds.io/config\"><Domain id=\"any\">"
         "<General><Interfaces><NetworkInterface name=\"" +
         iface +
         "\"/></Interfaces><AllowMulticast>false</AllowMulticast>"
         "<MaxMessageSize>65500B</MaxMessageSize></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
         "<MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers><Peer address=\"" +
         self + "\"/><Peer address=\"" + peer +
         "\"/></Peers></Discovery>"
         "</Domain></CycloneDDS>";
}
}  // namespace

namespace {
// Two hosts: network namespaces a (the vehicle) and b (the site) joined by a
// veth pair with addresses that exist only inside them; removed at the end.
struct TwoHosts {
  std::string id, a, b, va, vb, xa, xb, epoch, ip, state;
  bool ok = false;
  TwoHosts() {
    id = std::to_string(::getpid() % 100000);
    a = "hmA" + id, b = "hmB" + id, va = "hva" + id, vb = "hvb" + id;
    if (sh("ip netns add " + a) != 0 || sh("ip netns add " + b) != 0) return;
    if (sh("ip link add " + va + " type veth peer name " + vb) != 0) return;
    if (sh("ip link set " + va + " netns " + a) != 0 || sh("ip link set " + vb + " netns " + b) != 0) return;
    if (sh("ip netns exec " + a + " ip addr add 10.213.0.1/24 dev " + va) != 0) return;
    if (sh("ip netns exec " + b + " ip addr add 10.213.0.2/24 dev " + vb) != 0) return;
    for (const auto& [ns, dev] : {std::pair{a, va}, std::pair{b, vb}}) {
      if (sh("ip netns exec " + ns + " ip link set lo up") != 0) return;
      if (sh("ip netns exec " + ns + " ip link set " + dev + " up") != 0) return;
    }
    xa = testing::writeFile("host_a_" + id + ".xml", cyclone(va, "10.213.0.1", "10.213.0.2"));
    xb = testing::writeFile("host_b_" + id + ".xml", cyclone(vb, "10.213.0.2", "10.213.0.1"));
    state = "/tmp/helimap_it_2hosts_" + id;
    fs::remove_all(state);
    epoch = std::to_string(
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
            .count() +
        500'000'000LL);
    ip = fs::exists("/usr/sbin/ip") ? "/usr/sbin/ip" : (fs::exists("/sbin/ip") ? "/sbin/ip" : "/bin/ip");
    ok = true;
  }
  ~TwoHosts() {
    sh("ip netns del " + a);
    sh("ip netns del " + b);
  }
  // identity: a folder of helimap-pki (the process is secured), or "" (unsecured)
  std::unique_ptr<Child> on(const std::string& ns, std::vector<std::string> argv,
                            const std::string& identity = "") const {
    return onWith(ns, ns == a ? xa : xb, std::move(argv), identity);
  }
  std::unique_ptr<Child> onWith(const std::string& ns, const std::string& xml, std::vector<std::string> argv,
                                const std::string& identity = "") const {
    std::vector<std::string> full{ip, "netns", "exec", ns};
    full.insert(full.end(), argv.begin(), argv.end());
    std::vector<std::pair<std::string, std::string>> env{{"CYCLONEDDS_URI", "file://" + xml},
                                                         {"HELIMAP_MISSION_EPOCH_NS", epoch}};
    if (!identity.empty()) env.emplace_back("HELIMAP_IDENTITY", identity);
    return std::make_unique<Child>(full, env);
  }
  // bytes the vehicle's end of the veth sent so far
  [[nodiscard]] uint64_t vehicleTxBytes() const {
    std::ifstream in;
    const std::string tmp = state + "_tx";
    std::system(("ip netns exec " + a + " cat /sys/class/net/" + va + "/statistics/tx_bytes > " + tmp).c_str());
    in.open(tmp);
    uint64_t v = 0;
    in >> v;
    return v;
  }
};
void skipWithoutNetns() {
  if (::geteuid() != 0 || sh("ip netns list") != 0) {
    // not a pass: ctest reports it as skipped (SKIP_RETURN_CODE 77)
    std::cerr << "SKIPPED: needs root and iproute2 (ip netns)" << std::endl;
    std::_Exit(77);
  }
}
}  // namespace

TEST_CASE(
    "two hosts (network namespaces joined by a veth pair): a vehicle's map reaches the site's merger, DDS Security on",
    "[integration][mission][netns][slow][security]") {
  skipWithoutNetns();
  TwoHosts h;
  REQUIRE(h.ok);
  const std::string bin = testing::binDir();
  const std::string& a = h.a;
  const std::string& b = h.b;
  const std::string& state = h.state;
  // every process with its own identity of one PKI, as helimap-launch would hand them out
  const std::string pki = state + "/pki";
  REQUIRE(std::system((bin + "/helimap-pki mission " + pki +
                       " merger=merger gm=vehicle:1 lm=vehicle:1 nav=vehicle:1 drv=vehicle:1 >/dev/null")
                          .c_str()) == 0);
  auto id = [&](const std::string& n) { return pki + "/identities/" + n; };
  auto merger = h.on(
      b, {bin + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state + "/site"},
      id("merger"));
  auto gm = h.on(a,
                 {bin + "/helimap-global-mapper", "--config", "config/global_mapper.yaml", "--vehicle-id", "1", "--set",
                  "state_dir=" + state + "/vehicle", "--set", "delta_period_s=0.3"},
                 id("gm"));
  auto lm =
      h.on(a, {bin + "/helimap-local-mapper", "--config", "config/local_mapper.yaml", "--vehicle-id", "1"}, id("lm"));
  auto nav = h.on(a,
                  {bin + "/helimap-nav-source", "--config", "config/nav_source.yaml", "--vehicle-id", "1", "--set",
                   "flight_plan=tests/data/flight1.yaml", "--set", "start_delay_s=1.0"},
                  id("nav"));
  auto drv = h.on(a,
                  {bin + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml", "--vehicle-id", "1",
                   "--set", "sim.flight_plan=tests/data/flight1.yaml", "--set", "sim.start_delay_s=1.0"},
                  id("drv"));
  REQUIRE(nav->wait(120s) == 0);  // the flight is over
  REQUIRE(drv->wait(20s) == 0);
  CHECK(lm->stop() == 0);
  CHECK(gm->stop() == 0);  // its final delta crosses the veth before it exits
  CHECK_THAT(gm->output(), Catch::Contains("final delta acknowledged"));
  CHECK(merger->stop() == 0);
  const core::KdTree v = io::loadAnyMap(state + "/vehicle/vehicle1.hmap");
  const core::KdTree s = io::loadAnyMap(state + "/site/shared.hmap");
  size_t occ = 0;
  v.forEachLeaf([&](const core::Leaf& l) { occ += l.value > 0; });
  INFO("local mapper: " << lm->output().substr(0, 3000) << "\ndriver: " << drv->output().substr(0, 2000));
  CHECK(occ > 10);
  CHECK(s.sameFunction(core::mergeOf({&v}, s.options())));
  CHECK_THAT(merger->output(), Catch::Contains("DDS Security on"));
}

namespace {
// One vehicle over a radio-sized link to the site: the global mapper under a
// 57.6 kbit/s budget (7200 B/s) with packed leaves; the veth shaped (tbf) to
// twice the budget in the clean run, so the budget and not the qdisc sets the
// rate, and to the budget itself with faults: then also 5 % of the UDP packets
// dropped each way (nftables) and a 30 s partition in mid-flight. tc netem (delay, jitter, reordering) is used when
// the kernel has it; this one's does not (sch_netem: "unknown qdisc kind").
struct RadioFigures {
  double flight_s = 0, converge_s = 0, wire_bytes_per_s = 0, payload = 0, raw = 0, pieces = 0, backlog_s = 0;
  bool netem = false;
};
constexpr double kBudget = 7200;
double secondsSince(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
// A radio deployment's peering: only the vehicle's link process (the global
// mapper, participant index 0) peers with the site; the vehicle's other
// processes peer within the vehicle only, and the site knows the link
// process's discovery port alone, so no other participant's discovery or
// liveliness chatter crosses the radio (docs/dds.md).
std::string radioXml(const std::string& iface, const std::string& index, const std::vector<std::string>& peers) {
  std::string p;
  for (const auto& x : peers) p += "<Peer address=\"" + x + "\"/>";
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?><CycloneDDS xmlns=\"https://cdds.io/config\"><Domain id=\"any\">"
         "<General><Interfaces><NetworkInterface name=\"" +
         iface +
         "\"/></Interfaces><AllowMulticast>false</AllowMulticast>"
         "<MaxMessageSize>65500B</MaxMessageSize></General><Discovery><ParticipantIndex>" +
         index + "</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex><Peers>" + p +
         "</Peers></Discovery></Domain></CycloneDDS>";
}
RadioFigures radioFlight(TwoHosts& h, bool faults, bool secure = false) {
  RadioFigures f;
  const std::string bin = testing::binDir();
  // secure: each process with its own identity of one PKI (as helimap-launch hands them out)
  const std::string pki = h.state + "/pki";
  if (secure)
    REQUIRE(std::system((bin + "/helimap-pki mission " + pki +
                         " merger=merger gm=vehicle:1 lm=vehicle:1 nav=vehicle:1 drv=vehicle:1 >/dev/null")
                            .c_str()) == 0);
  auto id = [&](const std::string& n) { return secure ? pki + "/identities/" + n : std::string(); };
  // what the budget leaves DDS itself: secured, discovery, liveliness, heartbeats and acks are encrypted
  // and each data submessage carries its crypto header and tag (~1.4 kB/s more, measured: docs/security.md)
  const double reserved = secure ? 3000 : 1500;
  // RTPS port mapping: SPDP unicast of participant 0 = 7400 + 250 * domain + 10
  const std::string link_port = std::to_string(7400 + 250 * testing::testDomain() + 10);
  const std::string x_link =
      testing::writeFile("radio_link_" + h.id + ".xml", radioXml(h.va, "0", {"10.213.0.1", "10.213.0.2"}));
  const std::string x_internal =
      testing::writeFile("radio_internal_" + h.id + ".xml", radioXml(h.va, "auto", {"10.213.0.1"}));
  const std::string x_site = testing::writeFile("radio_site_" + h.id + ".xml",
                                                radioXml(h.vb, "auto", {"10.213.0.2", "10.213.0.1:" + link_port}));
  // clean: shaped to twice the budget (the budget, not the qdisc, must set the rate); faults: to the budget
  const std::string shaped = faults ? "57600bit" : "115200bit";
  for (const auto& [ns, dev] : {std::pair{h.a, h.va}, std::pair{h.b, h.vb}})
    REQUIRE(sh("ip netns exec " + ns + " tc qdisc add dev " + dev + " root tbf rate " + shaped +
               " burst 16kb latency 3s") == 0);
  if (faults) {
    // netem where the kernel has it: 200 ms +- 50 ms and reordering on top of the shaping
    f.netem = sh("ip netns exec " + h.a + " tc qdisc add dev " + h.va +
                 " parent 8001: handle 10: netem delay 200ms 50ms reorder 10% 50%") == 0;
    REQUIRE(sh("command -v nft") == 0);
    REQUIRE(sh("ip netns exec " + h.a + " nft add table inet loss") == 0);
    for (const char* hook : {"output", "input"}) {
      REQUIRE(sh("ip netns exec " + h.a + " nft add chain inet loss " + hook + " '{ type filter hook " + hook +
                 " priority 0; }'") == 0);
      REQUIRE(sh("ip netns exec " + h.a + " nft add rule inet loss " + hook +
                 " meta l4proto udp numgen random mod 100 '<' 5 drop") == 0);
    }
  }
  auto merger = h.onWith(
      h.b, x_site,
      {bin + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + h.state + "/site"},
      id("merger"));
  auto gm = h.onWith(
      h.a, x_link,
      {bin + "/helimap-global-mapper", "--config", "config/global_mapper.yaml", "--vehicle-id", "1", "--set",
       "state_dir=" + h.state + "/vehicle", "--set", "delta_period_s=0.25", "--set", "link.budget_bytes_per_s=7200",
       "--set", "link.reserved_bytes_per_s=" + std::to_string(static_cast<int>(reserved)), "--set", "link.burst_s=2",
       "--set", "compress=true", "--set", "final_flush_s=300"},
      id("gm"));
  std::this_thread::sleep_for(1s);  // the link process holds participant index 0
  auto lm =
      h.onWith(h.a, x_internal,
               {bin + "/helimap-local-mapper", "--config", "config/local_mapper.yaml", "--vehicle-id", "1"}, id("lm"));
  std::this_thread::sleep_for(secure ? 5s : 2s);  // discovery (and the handshakes) done before the count starts
  const uint64_t tx0 = h.vehicleTxBytes();
  const auto t0 = std::chrono::steady_clock::now();
  auto nav = h.onWith(h.a, x_internal,
                      {bin + "/helimap-nav-source", "--config", "config/nav_source.yaml", "--vehicle-id", "1", "--set",
                       "flight_plan=tests/data/flight1.yaml", "--set", "start_delay_s=0.5"},
                      id("nav"));
  auto drv = h.onWith(h.a, x_internal,
                      {bin + "/helimap-scanner-driver", "--config", "config/scanner_driver.yaml", "--vehicle-id", "1",
                       "--set", "sim.flight_plan=tests/data/flight1.yaml", "--set", "sim.start_delay_s=0.5"},
                      id("drv"));
  double heal_s = 0;
  if (faults) {
    std::this_thread::sleep_for(8s);
    REQUIRE(sh("ip netns exec " + h.a + " nft add table inet part") == 0);
    for (const char* hook : {"output", "input"}) {
      REQUIRE(sh("ip netns exec " + h.a + " nft add chain inet part " + hook + " '{ type filter hook " + hook +
                 " priority 0; }'") == 0);
      REQUIRE(sh("ip netns exec " + h.a + " nft add rule inet part " + hook + " oifname != lo iifname != lo drop") ==
              0);
    }
    std::this_thread::sleep_for(30s);
    REQUIRE(sh("ip netns exec " + h.a + " nft delete table inet part") == 0);
    heal_s = secondsSince(t0);
  }
  REQUIRE(nav->wait(180s) == 0);  // the flight is over: no more changes
  f.flight_s = secondsSince(t0);
  REQUIRE(drv->wait(20s) == 0);
  CHECK(lm->stop() == 0);
  CHECK(gm->stop(std::chrono::milliseconds(320000)) == 0);  // drains the backlog within the budget, then exits
  const double done_s = secondsSince(t0);
  const uint64_t tx1 = h.vehicleTxBytes();
  CHECK_THAT(gm->output(), Catch::Contains("final delta acknowledged"));
  CHECK(merger->stop() == 0);
  f.converge_s = done_s - std::max(f.flight_s, heal_s);
  f.wire_bytes_per_s = (tx1 - tx0) / done_s;
  std::smatch m;
  const std::string out = gm->output();
  if (std::regex_search(out, m, std::regex("link: (\\d+) pieces, (\\d+) payload bytes for (\\d+) raw bytes"))) {
    f.pieces = std::stod(m[1]);
    f.payload = std::stod(m[2]);
    f.raw = std::stod(m[3]);
  }
  // what was left to send when the changes stopped, at the budget's rate
  const double needed = f.payload + f.pieces * 1000;  // the per-piece overhead the budget counts
  const double rate = kBudget - reserved;             // the budget less what it reserves for DDS itself
  f.backlog_s = std::max(0.0, needed - rate * (std::max(f.flight_s, heal_s) - (faults ? 30 : 0))) / rate;
  const core::KdTree v = io::loadAnyMap(h.state + "/vehicle/vehicle1.hmap");
  const core::KdTree s = io::loadAnyMap(h.state + "/site/shared.hmap");
  INFO("global mapper: " << out.substr(out.size() > 3000 ? out.size() - 3000 : 0));
  std::ofstream(h.state + "_global_mapper.log") << out;
  CHECK(s.sameFunction(core::mergeOf({&v}, s.options())));  // lossless in the end
  // no piece applied twice; what the arbiter saw, for the note
  std::set<std::string> applied;
  std::map<std::string, int> events;
  for (const auto& r : readLockLog(h.state + "/site/lock_log.csv")) {
    ++events[r.event];
    if (r.event == "apply") CHECK(applied.insert(r.detail.substr(0, r.detail.find(' '))).second);
  }
  CHECK(applied.size() >= 1);
  std::cout << "arbiter events:";
  for (const auto& [e, n] : events) std::cout << " " << e << "=" << n;
  std::cout << std::endl;
  std::cout << (faults ? "radio link with 5 % loss and a 30 s partition" : "radio link") << ": budget 7200 B/s; flight "
            << f.flight_s << " s; wire (veth tx, vehicle -> site, all traffic) " << f.wire_bytes_per_s
            << " B/s; payload " << f.payload << " B packed from " << f.raw << " B raw (ratio "
            << (f.raw > 0 ? f.payload / f.raw : 0) << ") in " << f.pieces << " pieces; backlog at the end "
            << f.backlog_s << " s of budget; converged " << f.converge_s << " s after "
            << (faults ? "the partition healed / the flight ended" : "the flight ended")
            << (faults ? (f.netem ? " (netem delay+reorder on)" : " (no netem in this kernel: no delay/reorder)") : "")
            << std::endl;
  return f;
}
}  // namespace

TEST_CASE(
    "two hosts over a 57.6 kbit/s radio: the deltas keep to the budget on the wire and the shared map "
    "converges to the vehicle's",
    "[integration][mission][netns][slow]") {
  skipWithoutNetns();
  TwoHosts h;
  REQUIRE(h.ok);
  const RadioFigures f = radioFlight(h, false);
  CHECK(f.wire_bytes_per_s <= 1.10 * kBudget);
  CHECK(f.payload < f.raw);                    // compressed
  CHECK(f.converge_s <= f.backlog_s + 1 + 8);  // ceil(backlog / budget) + a few seconds
}

TEST_CASE(
    "two hosts over a 57.6 kbit/s radio with DDS Security: the secured deltas keep to the budget on the wire and the "
    "shared map converges",
    "[integration][mission][netns][slow][security]") {
  skipWithoutNetns();
  TwoHosts h;
  REQUIRE(h.ok);
  const RadioFigures f = radioFlight(h, false, true);
  CHECK(f.wire_bytes_per_s <= 1.10 * kBudget);
  CHECK(f.converge_s <= f.backlog_s + 1 + 8);
}

TEST_CASE(
    "two hosts over a lossy radio with a 30 s partition: leases expire and recover, and the shared map "
    "converges after it heals",
    "[integration][mission][netns][slow]") {
  skipWithoutNetns();
  TwoHosts h;
  REQUIRE(h.ok);
  const RadioFigures f = radioFlight(h, true);
  CHECK(f.converge_s < 120);
}

// The test mission with flights of `turns` orbits over the block (long enough for the faults a test
// injects), and max_duration_s to match.
// turns2: vehicle 2's orbits (default: turns; its orbit is 1.5 times as long as vehicle 1's)
std::string longMission(double turns, double turns2 = -1) {
  for (int v = 1; v <= 2; ++v)
    testing::writeFile("longflight" + std::to_string(v) + ".yaml",
                       "start: [" + std::string(v == 1 ? "60, -60" : "40, 8") +
                           ", -1.0]\nsteps:\n"
                           "  - takeoff: {altitude_m: 9, speed_mps: 3}\n"
                           "  - orbit: {center: [30, -20], radius_m: " +
                           std::string(v == 1 ? "30" : "45") +
                           ", speed_mps: 6, turns: " + std::to_string(v == 2 && turns2 > 0 ? turns2 : turns) +
                           ", clockwise: " + (v == 1 ? "true" : "false") +
                           "}\n"
                           "  - land: {speed_mps: 3}\nnav_noise: {position_sigma_m: 0.02, seed: " +
                           std::to_string(20 + v) + "}\n");
  std::string text = missionText("[1, 2]");
  text = std::regex_replace(text, std::regex("max_duration_s: 240"), "max_duration_s: 3000");
  return std::regex_replace(text, std::regex("tests/data/flight\\{vehicle\\}.yaml"),
                            "/tmp/helimap_it_" + std::to_string(::getpid()) + "_longflight{vehicle}.yaml");
}

// The crash test of docs/reliability.md: kill -9 of the merger and of both global mappers at random
// moments of a mission, over and over. HELIMAP_CRASH_KILLS sets how many (the suite: 12; the
// figures in docs/reliability.md: 400). After every restart of the merger, what it holds of each
// vehicle is at least what it had applied (and so acknowledged) before the kill; no delta is applied
// twice; at the end the shared map is the merge of the vehicles' maps, cell for cell.
TEST_CASE("crash loop: kill -9 of the merger and the global mappers at random moments loses nothing acknowledged",
          "[integration][mission][slow][crash]") {
  const char* env = std::getenv("HELIMAP_CRASH_KILLS");
  const int kills = env ? std::max(3, std::atoi(env)) : 12;
  const std::string out = "/tmp/helimap_it_crash_" + std::to_string(::getpid());
  fs::remove_all(out);
  // both vehicles fly as long (vehicle 2's orbit is 1.5 times longer), about 7 s of flight a kill
  const double turns = 0.5 + kills / 4.5;
  std::string text = longMission(turns, turns / 1.5);
  text = std::regex_replace(text, std::regex("max_duration_s: 3000"),
                            "max_duration_s: " + std::to_string(std::max(3000, static_cast<int>(600 + turns * 40))));
  text = std::regex_replace(text, std::regex("restart: \\{[^}]*\\}"),
                            "restart: {max_restarts: 1000, backoff_s: 0.1, backoff_max_s: 0.2}");
  const std::string m = testing::writeFile("crash.yaml", text);
  Child l({testing::binDir() + "/helimap-launch", m, "--out", out});
  auto pidOf = [&](const std::string& label) {
    const std::regex re("started " + label + " \\(pid ([0-9]+)\\)");
    const std::string log = l.output();
    int pid = -1;
    for (auto it = std::sregex_iterator(log.begin(), log.end(), re); it != std::sregex_iterator(); ++it)
      pid = std::stoi((*it)[1]);
    return pid;
  };
  REQUIRE(l.waitFor("started scanner_driver.2", 30s));
  std::this_thread::sleep_for(4s);  // the flights are up (start delay 1.5 s)
  std::mt19937 rng(static_cast<unsigned>(::getpid()));
  // half the kills are of the merger, a quarter of each global mapper
  const std::vector<std::string> targets{"map_merger", "global_mapper.1", "map_merger", "global_mapper.2"};
  std::map<std::string, int> killed;
  // deltas applied so far (of one vehicle; 0: any), from the merger's lock log
  auto appliedCount = [&](uint32_t vehicle) {
    std::ifstream in(out + "/state/lock_log.csv");
    size_t n = 0;
    for (std::string line; std::getline(in, line);) {
      const auto a = line.find(",apply,");
      if (a != std::string::npos &&
          (vehicle == 0 || line.compare(a + 7, std::to_string(vehicle).size() + 1, std::to_string(vehicle) + ",") == 0))
        ++n;
    }
    return n;
  };
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> recover_s;  // kill -> the next delta of the killed one applied
  for (int k = 0; k < kills; ++k) {
    const std::string& who = targets[static_cast<size_t>(k) % targets.size()];
    const uint32_t vehicle = who == "map_merger" ? 0 : static_cast<uint32_t>(who.back() - '0');
    // a kill at a random moment while deltas flow: after the last restart has applied one again
    const size_t before = appliedCount(vehicle);
    const auto t_kill = std::chrono::steady_clock::now();
    const int pid = pidOf(who);
    REQUIRE(pid > 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 1200)(rng)));
    if (l.output().find("mission complete") != std::string::npos) break;
    if (::kill(pid, SIGKILL) != 0) continue;
    ++killed[who];
    const auto until = std::chrono::steady_clock::now() + 60s;
    while ((pidOf(who) == pid || appliedCount(vehicle) <= before) && std::chrono::steady_clock::now() < until &&
           l.output().find("mission complete") == std::string::npos)
      std::this_thread::sleep_for(50ms);
    REQUIRE(pidOf(who) != pid);
    recover_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count());
  }
  const double kill_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const int st = l.wait(std::chrono::seconds(600 + kills * 3));
  INFO(l.output().substr(l.output().size() > 6000 ? l.output().size() - 6000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  const std::string log = l.output();
  std::cout << "crash loop: " << killed["map_merger"] << " kills of the merger, " << killed["global_mapper.1"] << " + "
            << killed["global_mapper.2"] << " of the global mappers in " << kill_s << " s" << std::endl;
  if (!recover_s.empty()) {
    std::sort(recover_s.begin(), recover_s.end());
    std::cout << "crash loop: kill -> next delta of the killed process applied: median "
              << recover_s[recover_s.size() / 2] << " s, max " << recover_s.back() << " s" << std::endl;
  }
  CHECK(killed["map_merger"] + killed["global_mapper.1"] + killed["global_mapper.2"] >= kills * 2 / 3);
  // every restart loaded its state: nothing quarantined
  CHECK(log.find("rejected (") == std::string::npos);
  CHECK(log.find("journal entry skipped") == std::string::npos);
  // the lock log: after each start of the merger, each vehicle's version is at least the newest one
  // applied before it; (vehicle, version) applied once; tokens increase
  const auto rows = readLockLog(out + "/state/lock_log.csv");
  std::map<uint32_t, uint64_t> applied_max;
  std::set<std::pair<uint32_t, uint64_t>> applied;
  size_t starts = 0, applies = 0;
  uint64_t last_token = 0;
  auto field = [](const std::string& detail, const std::string& key) -> std::string {
    const auto p = detail.find(key + "=");
    if (p == std::string::npos) return {};
    const auto e = detail.find(' ', p);
    return detail.substr(p + key.size() + 1, e == std::string::npos ? std::string::npos : e - p - key.size() - 1);
  };
  for (const auto& r : rows) {
    if (r.event == "start") {
      ++starts;
      std::map<uint32_t, uint64_t> held;
      std::stringstream vs(r.detail.substr(r.detail.find('=') + 1));
      for (std::string kv; vs >> kv;)
        held[static_cast<uint32_t>(std::stoul(kv.substr(0, kv.find(':'))))] = std::stoull(kv.substr(kv.find(':') + 1));
      for (const auto& [v, ver] : applied_max) {
        INFO("merger start " << starts << ": vehicle " << v << " applied up to " << ver << " before it");
        CHECK(held[v] >= ver);
      }
    } else if (r.event == "apply") {
      ++applies;
      const uint64_t ver = std::stoull(field(r.detail, "version"));
      CHECK(applied.insert({r.vehicle, ver}).second);
      applied_max[r.vehicle] = std::max(applied_max[r.vehicle], ver);
    } else if (r.event == "grant") {
      CHECK(r.token >= last_token);  // equal: a renewal of the same lease
      last_token = r.token;
    }
  }
  std::cout << "crash loop: " << starts << " merger starts, " << applies << " deltas applied" << std::endl;
  CHECK(starts == static_cast<size_t>(killed["map_merger"]) + 1);
  CHECK(applies > static_cast<size_t>(kills));
  checkSharedEqualsMerge(out, {1, 2});
}

// A standby merger (docs/reliability.md, "No single point of failure"): two mergers with their own
// state folders elect a primary; kill -9 of the primary -> the standby grants within lease + 1 s
// and holds every delta the primary acknowledged; the killed one comes back as standby; SIGSTOP of
// the new primary past its lease -> the other takes over, and the stopped one, resumed, grants and
// applies nothing after that takeover and rejoins as standby; at the end both mergers hold the merge
// of the vehicles' maps, cell for cell.
TEST_CASE("standby merger: kill -9 and SIGSTOP of the primary, the standby takes over, no acknowledged delta lost",
          "[integration][mission][slow][ha]") {
  const std::string out = "/tmp/helimap_it_ha_" + std::to_string(::getpid());
  fs::remove_all(out);
  constexpr double kLease = 2.0;
  std::string text = longMission(1.6);
  const std::string ha = "\"ha.enabled=true\", \"ha.lease_s=" + std::to_string(kLease) + "\"";
  text = std::regex_replace(text, std::regex("set: \\[\"state_dir=\\{out\\}/state\", \"save_interval_s=1.0\"\\]\\n"),
                            "set: [\"state_dir={out}/state\", \"save_interval_s=1.0\", " + ha +
                                ", \"ha.merger_id=1\"]\n"
                                "  - name: map_merger_b\n"
                                "    exe: helimap-map-merger\n"
                                "    config: config/map_merger.yaml\n"
                                "    set: [\"state_dir={out}/state_b\", \"save_interval_s=1.0\", " +
                                ha + ", \"ha.merger_id=2\", \"ha.role=standby\"]\n",
                            std::regex_constants::format_first_only);
  REQUIRE(text.find("map_merger_b") != std::string::npos);
  testing::Mission mission(testing::writeFile("ha.yaml", text), {}, out);
  const std::string log_a = out + "/state/lock_log.csv", log_b = out + "/state_b/lock_log.csv";
  auto rowsOf = [](const std::string& path) {
    return fs::exists(path) ? readLockLog(path) : std::vector<LockLogRow>{};
  };
  auto count = [&](const std::string& path, const std::string& event, int64_t after = INT64_MIN) {
    size_t n = 0;
    for (const auto& r : rowsOf(path)) n += r.event == event && r.t > after;
    return n;
  };
  auto waitUntil = [](const std::function<bool()>& f, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!f()) {
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(20ms);
    }
    return true;
  };
  auto versionsOf = [](const std::string& detail) {
    std::map<uint32_t, uint64_t> held;
    std::stringstream vs(detail.substr(detail.find('=') + 1));
    for (std::string kv; vs >> kv;)
      held[static_cast<uint32_t>(std::stoul(kv.substr(0, kv.find(':'))))] = std::stoull(kv.substr(kv.find(':') + 1));
    return held;
  };
  // every delta `log` shows applied is held in `held` (a takeover's versions)
  auto holdsAllApplied = [&](const std::string& log, const std::map<uint32_t, uint64_t>& held) {
    size_t n = 0;
    for (const auto& r : rowsOf(log)) {
      if (r.event != "apply") continue;
      const auto p = r.detail.find("version=");
      const uint64_t ver = std::stoull(r.detail.substr(p + 8));
      INFO("vehicle " << r.vehicle << " version " << ver << " applied at " << r.t);
      CHECK(held.count(r.vehicle));
      if (held.count(r.vehicle)) CHECK(held.at(r.vehicle) >= ver);
      ++n;
    }
    return n;
  };
  REQUIRE(mission.waitForLog("started scanner_driver.2", 30s));
  // merger 1 (preferred) takes over, merger 2 follows it with its state, deltas flow
  REQUIRE(waitUntil([&] { return count(log_a, "takeover") == 1 && count(log_b, "state") >= 1; }, 30s));
  REQUIRE(waitUntil([&] { return count(log_a, "apply") >= 8; }, 60s));
  CHECK(count(log_b, "takeover") == 0);

  // 1. kill -9 of the primary
  const pid_t a_pid = mission.pidOf("map_merger");
  const size_t b_grants = count(log_b, "grant");
  REQUIRE(mission.kill("map_merger"));
  const auto t_kill = std::chrono::steady_clock::now();
  REQUIRE(waitUntil([&] { return count(log_b, "grant") > b_grants; }, 20s));
  const double grant_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
  std::cout << "standby merger: kill -9 of the primary -> the standby's first grant " << grant_s << " s (lease "
            << kLease << " s)" << std::endl;
  CHECK(grant_s <= kLease + 1.0);
  std::vector<LockLogRow> takeovers_b;
  for (const auto& r : rowsOf(log_b))
    if (r.event == "takeover") takeovers_b.push_back(r);
  REQUIRE(takeovers_b.size() == 1);
  const size_t applied_a = holdsAllApplied(log_a, versionsOf(takeovers_b[0].detail));
  std::cout << "standby merger: the standby held all " << applied_a << " deltas merger 1 had applied" << std::endl;
  CHECK(applied_a >= 8);
  // the killed one is restarted and follows the new primary
  REQUIRE(mission.waitForRestart("map_merger", a_pid, 10s));
  REQUIRE(waitUntil([&] { return count(log_a, "state", takeovers_b[0].t) >= 1; }, 30s));
  REQUIRE(waitUntil([&] { return count(log_b, "apply", takeovers_b[0].t) >= 4; }, 30s));

  // 2. SIGSTOP of the new primary past its lease, then SIGCONT
  REQUIRE(mission.pause("map_merger_b"));
  const size_t a_takeovers = count(log_a, "takeover");
  REQUIRE(waitUntil([&] { return count(log_a, "takeover") > a_takeovers; }, 20s));
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(kLease * 1000)));
  REQUIRE(mission.resume("map_merger_b"));
  std::vector<LockLogRow> takeovers_a;
  for (const auto& r : rowsOf(log_a))
    if (r.event == "takeover") takeovers_a.push_back(r);
  const LockLogRow t2 = takeovers_a.back();
  CHECK(holdsAllApplied(log_b, versionsOf(t2.detail)) >= 4);
  // the resumed one rejoins as standby, with the state of merger 1
  REQUIRE(waitUntil([&] { return count(log_b, "state", t2.t) >= 1; }, 30s));
  const int st = mission.wait(300s);
  INFO(mission.log().substr(mission.log().size() > 6000 ? mission.log().size() - 6000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  // no split brain: after merger 1 took over, merger 2 granted nothing and applied nothing
  size_t late = 0;
  for (const auto& r : rowsOf(log_b))
    if ((r.event == "grant" || r.event == "apply") && r.t >= t2.t) {
      ++late;
      INFO(r.event << " at " << r.t << " after the takeover at " << t2.t);
      CHECK(false);
    }
  CHECK(late == 0);
  // it stepped down: its authority found lapsed (candidate), or the new primary's heartbeat read first (yield)
  CHECK(count(log_b, "candidate", t2.t) + count(log_b, "yield", t2.t) >= 1);
  // tokens increase across both takeovers (the term is in their high bits)
  uint64_t a1 = 0, b1 = 0, a2 = UINT64_MAX;
  for (const auto& r : rowsOf(log_a)) {
    if (r.event != "grant") continue;
    if (r.t < takeovers_b[0].t)
      a1 = std::max(a1, r.token);  // merger 1's first term
    else
      a2 = std::min(a2, r.token);  // its second
  }
  for (const auto& r : rowsOf(log_b))
    if (r.event == "grant") b1 = std::max(b1, r.token);
  CHECK(a1 > 0);
  CHECK(b1 > a1);
  CHECK(a2 > b1);
  CHECK(a2 != UINT64_MAX);
  // both mergers hold the merge of the vehicles' maps
  checkSharedEqualsMerge(out, {1, 2});
  checkSharedEqualsMerge(out, {1, 2}, out + "/state_b");
}

// Clock faults (docs/reliability.md): vehicle 2's host runs 2 s ahead of the site's from the start;
// vehicle 1's scanner driver steps its clock back 2 s at mission time 12 s (its samples then claim
// to be 2 s old), its nav source drifts 100 ppm. The leases are decided on the merger's clock and
// durations only, so every vehicle's deltas are applied; vehicle 1's local mapper refuses every
// sample stamped 2 s off its own clock rather than pair it with a pose of another moment. Vehicle
// 3's driver steps forward 2 s at 12 s: for 0.5 s it stamps on its model of the old clock, then it
// follows the new one, 2 s ahead of its local mapper's, which refuses those samples too.
TEST_CASE("clock faults: a vehicle 2 s ahead of the site, drivers stepped 2 s back and forward, a nav drifting",
          "[integration][mission][clock]") {
  const std::string out = "/tmp/helimap_it_clock_" + std::to_string(::getpid());
  fs::remove_all(out);
  testing::Mission::Options o{
      testing::writeFile("clock.yaml", missionText("[1, 2, 3]")),
      out,
      {},
      testing::defaultPaths(),
      {{"HELIMAP_CLOCK_FAULT",
        "2:step:2@0,1/scanner_driver:step:-2@12,1/nav_source:drift:100,3/scanner_driver:step:2@12"}}};
  testing::Mission mission(o);
  const int st = mission.wait(240s);
  INFO(mission.log().substr(mission.log().size() > 6000 ? mission.log().size() - 6000 : 0));
  REQUIRE(st != -1);
  REQUIRE(WEXITSTATUS(st) == 0);
  const std::string log = mission.log();
  CHECK_THAT(mission.logOf("scanner_driver.1"), Catch::Contains("clock stepped by -2.0"));
  CHECK_THAT(mission.logOf("global_mapper.2"), Catch::Contains("clock stepped by 2.0"));
  CHECK_THAT(mission.logOf("nav_source.1"), Catch::Contains("clock drifting 100.0"));
  CHECK_THAT(mission.logOf("map_merger"), !Catch::Contains("HELIMAP_CLOCK_FAULT"));
  // vehicle 1: the samples after the step are refused, none integrated with a pose 2 s away
  const std::string lm1 = mission.logOf("local_mapper.1"), lm2 = mission.logOf("local_mapper.2");
  CHECK_THAT(lm1,
             Catch::Contains("a ScanBatch stamped 2.0") && Catch::Contains("s behind this process's clock refused"));
  auto integrated = [](const std::string& l) {
    const std::regex re("from each sample's stamp to the local map: .* \\(([0-9]+) samples\\)");
    std::smatch m;
    return std::regex_search(l, m, re) ? std::stoull(m[1]) : 0ull;
  };
  const unsigned long long n1 = integrated(lm1), n2 = integrated(lm2);
  std::cout << "clock faults: local map 1 integrated " << n1 << " samples (driver stepped back at 12 s), 2 " << n2
            << " (its whole host 2 s ahead of the site)" << std::endl;
  CHECK(n1 > 500 * 5);   // before the step (the flights start at 1.5 s)
  CHECK(n1 < 500 * 12);  // and nothing after it: at most the 12 s before it at 500 Hz
  CHECK(n2 > 500 * 18);  // vehicle 2 mapped its whole flight (about 24 s)
  const unsigned long long n3 = integrated(mission.logOf("local_mapper.3"));
  std::cout << "clock faults: local map 3 integrated " << n3 << " samples (driver stepped forward at 12 s)"
            << std::endl;
  {
    const std::string d3 = mission.logOf("scanner_driver.3");
    std::smatch m;
    REQUIRE(std::regex_search(d3, m, std::regex("the clock was stepped forward by ([0-9]+) ms")));
    CHECK(std::abs(std::stoi(m[1]) - 2000) <= 20);
  }
  CHECK(n3 > 500 * 5);
  CHECK(n3 < 500 * 12);
  CHECK_THAT(lm2, !Catch::Contains("stamp_skew") && !Catch::Contains("refused (max_stamp_skew_ms"));
  // the leases: both vehicles' deltas applied under tokens of the merger's own clock
  const auto rows = readLockLog(out + "/state/lock_log.csv");
  checkLockLog(rows, 3);
  checkSharedEqualsMerge(out, {1, 2, 3});
}

// Disk faults (docs/reliability.md): the state directory is a small tmpfs the test mounts, filled
// up, made read-only and a saved map replaced by a directory, each mid-mission and then cleared.
// Each fault: a clear error in the log, the last good map intact on disk, mapping goes on in
// memory; when it clears, saving resumes; at the end the shared map is the merge of the vehicles'.
TEST_CASE("disk faults mid-mission: full, read-only, a map replaced by a directory, and saving resumes after each",
          "[integration][mission][slow][disk]") {
  if (::geteuid() != 0) {
    WARN("not root: cannot mount the test's tmpfs; skipped");
    return;
  }
  const std::string out = "/tmp/helimap_it_disk_" + std::to_string(::getpid());
  const std::string state = out + "/state";
  fs::remove_all(out);
  fs::create_directories(state);
  REQUIRE(std::system(("mount -t tmpfs -o size=16m helimap-test " + state).c_str()) == 0);
  struct Unmount {  // whatever is still mounted when the test ends: the read-only layers, then the tmpfs
    std::string out, state;
    ~Unmount() {
      (void)std::system(("umount -l " + out + "/ro_stage 2>/dev/null").c_str());
      for (int i = 0; i < 3; ++i) (void)std::system(("umount -l " + state + " 2>/dev/null").c_str());
    }
  } unmount{out, state};
  const std::string m = testing::writeFile("disk.yaml", longMission(3.5));
  Child l({testing::binDir() + "/helimap-launch", m, "--out", out});
  REQUIRE(l.waitFor("started scanner_driver.2", 30s));
  auto loads = [&](const std::string& path) {
    try {
      const auto b = io::readFile(path);
      if (!b) return false;
      (void)core::decodeShared(*b, core::KdTreeOptions{});
      return true;
    } catch (const std::exception&) {
      return false;
    }
  };
  auto mtime = [&](const std::string& p) {
    std::error_code ec;
    return fs::last_write_time(p, ec);
  };
  auto savedAfter = [&](const std::string& p, fs::file_time_type t, std::chrono::seconds within) {
    const auto until = std::chrono::steady_clock::now() + within;
    while (std::chrono::steady_clock::now() < until) {
      if (mtime(p) > t && loads(p)) return true;
      std::this_thread::sleep_for(100ms);
    }
    return false;
  };
  const std::string shared = state + "/shared.hmap";
  REQUIRE(savedAfter(shared, fs::file_time_type::min(), 20s));
  std::this_thread::sleep_for(5s);  // deltas flow

  // 1. full
  REQUIRE(std::system(("dd if=/dev/zero of=" + state + "/filler bs=64k 2>/dev/null; sync").c_str()) >= 0);
  CHECK(l.waitFor("No space left on device", 10s));
  CHECK(loads(shared));  // the last good map
  auto t = fs::file_time_type::clock::now();
  fs::remove(state + "/filler");
  CHECK(savedAfter(shared, t, 15s));

  // 2. read-only: a read-only bind mount over the directory (the files the processes hold open
  // stay writable, as after a remount with open files refused; every new file is refused). The
  // mount is made read-only at a stage no process knows, and only then bound over the directory
  // (a bind keeps the read-only flag), so it is read-only from its first moment: made in place,
  // a save between the bind and the remount kept a file open through it, and the remount was
  // refused ("busy") for as long as that file stayed open (seen in fresh clones' CI). It is
  // cleared by lazy unmounts, which a file still open through it does not hold up.
  const std::string stage = out + "/ro_stage";
  fs::create_directories(stage);
  REQUIRE(std::system(("mount --bind " + state + " " + stage).c_str()) == 0);
  REQUIRE(std::system(("mount -o remount,ro,bind " + stage).c_str()) == 0);
  REQUIRE(std::system(("mount --bind " + stage + " " + state).c_str()) == 0);
  CHECK(l.waitFor("Read-only file system", 10s));
  CHECK(loads(shared));
  t = fs::file_time_type::clock::now();
  REQUIRE(std::system(("umount -l " + state + " && umount -l " + stage).c_str()) == 0);
  CHECK(savedAfter(shared, t, 15s));

  // 3. the shared map replaced by a directory (the last good one kept aside)
  fs::rename(shared, shared + ".good");
  fs::create_directory(shared);
  CHECK(l.waitFor("Is a directory", 10s));
  CHECK(loads(shared + ".good"));
  t = fs::file_time_type::clock::now();
  fs::remove(shared);
  CHECK(savedAfter(shared, t, 15s));

  waitMissionOk(l);
  const std::string log = l.output();
  CHECK(log.find("fatal") == std::string::npos);  // no process gave up
  CHECK(log.find("killed by signal") == std::string::npos);
  checkSharedEqualsMerge(out, {1, 2});
}

namespace {
// How alike two maps are, over the 0.5 m cells of the union of their leaves' extent:
// `classes`: the share of the cells known to either (occupied or free) that both
// classify alike (occupied / free / unknown); `occupied`: the occupied cells of
// both over those of either (Jaccard).
struct Likeness {
  double classes = 0, occupied = 0;
};
Likeness likeness(const core::KdTree& a, const core::KdTree& b) {
  core::Vec3 lo = core::Vec3::Constant(1e9), hi = core::Vec3::Constant(-1e9);
  for (const core::KdTree* t : {&a, &b})
    t->forEachLeaf([&](const core::Leaf& l) {
      if (l.value == 0) return;
      lo = lo.cwiseMin(l.box.lo);
      hi = hi.cwiseMax(l.box.hi);
    });
  const auto cls = [](const core::KdTree& t, const core::Vec3& p) {
    const auto leaf = t.leafAt(p);
    return !leaf || leaf->value == 0 ? 0 : (leaf->value > 0 ? 1 : -1);
  };
  size_t known = 0, same = 0, occ_any = 0, occ_both = 0;
  for (double x = lo.x() + 0.25; x < hi.x(); x += 0.5)
    for (double y = lo.y() + 0.25; y < hi.y(); y += 0.5)
      for (double z = lo.z() + 0.25; z < hi.z(); z += 0.5) {
        const core::Vec3 p(x, y, z);
        const int ca = cls(a, p), cb = cls(b, p);
        if (ca == 0 && cb == 0) continue;
        ++known;
        same += ca == cb;
        occ_any += ca == 1 || cb == 1;
        occ_both += ca == 1 && cb == 1;
      }
  return {known ? static_cast<double>(same) / static_cast<double>(known) : 0.0,
          occ_any ? static_cast<double>(occ_both) / static_cast<double>(occ_any) : 0.0};
}
}  // namespace

TEST_CASE("simulated time: the test mission at --speed 10 runs its flights in a tenth of the time and maps the same",
          "[integration][mission][simtime][slow]") {
  struct Run {
    double real_s;
    std::string out;
  };
  const auto run = [&](const std::string& speed, const std::string& tag) {
    const std::string out = "/tmp/helimap_it_speed" + tag + "_" + std::to_string(::getpid());
    fs::remove_all(out);
    const auto t0 = std::chrono::steady_clock::now();
    testing::Mission m(testing::writeFile("ms" + tag + ".yaml", missionText("[1, 2]")), {"--speed", speed}, out);
    // the launcher publishes the clock it hands every process: speed, epoch, and mission time by the formula
    helimap_msg_MissionClock clock{};
    int64_t got_at_real = 0;
    REQUIRE(testing::waitForSample<helimap_msg_MissionClock>(
        m.participant(), dds::topics::kClock,
        [&](const helimap_msg_MissionClock& c) {
          clock = c;
          got_at_real =
              std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
                  .count();
          return c.mission_ns > 0;
        },
        30s));
    CHECK(clock.speed == std::stod(speed));
    const double expected_ns = static_cast<double>(got_at_real - clock.epoch_realtime_ns) * clock.speed;
    CHECK(std::abs(expected_ns - static_cast<double>(clock.mission_ns)) < 0.5e9 * clock.speed);  // written <= 0.5 s ago
    const int st = m.wait(240s);
    INFO(m.log().substr(m.log().size() > 6000 ? m.log().size() - 6000 : 0));
    REQUIRE(st != -1);
    REQUIRE(WEXITSTATUS(st) == 0);
    if (speed != "1")
      CHECK(m.log().find("simulated time: the mission clock runs at " + speed + "x") != std::string::npos);
    return Run{std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), out};
  };
  // two runs at real time: how much thread timing alone changes the maps; then one at 10x
  const Run real = run("1", "1a"), again = run("1", "1b"), fast = run("10", "10");
  std::cout << "simulated time: the test mission took " << real.real_s << " s and " << again.real_s << " s at 1x, "
            << fast.real_s << " s at 10x" << std::endl;
  // the flights (27 mission seconds) take a tenth; the real-time parts (3 s head start, 2 s drain, the stops) do not
  CHECK(fast.real_s < real.real_s / 2.5);
  for (const std::string map : {"vehicle1", "vehicle2", "shared"}) {
    const core::KdTree a = io::loadAnyMap(real.out + "/state/" + map + ".hmap");
    const core::KdTree b = io::loadAnyMap(again.out + "/state/" + map + ".hmap");
    const core::KdTree c = io::loadAnyMap(fast.out + "/state/" + map + ".hmap");
    const Likeness base = likeness(a, b), sim = likeness(a, c);
    std::cout << "simulated time: " << map << ": 1x vs 1x: classes " << base.classes << ", occupied " << base.occupied
              << "; 1x vs 10x: classes " << sim.classes << ", occupied " << sim.occupied << std::endl;
    // Thread timing alone makes two runs at 1x differ (measured: occupied 0.65-0.90, classes 0.94-0.98);
    // 1x vs 10x: occupied 0.60-0.82, classes 0.92-0.95, by 0.06-0.24 below the 1x pair on a loaded CI run
    // (docs/conventions.md, "Simulated time")
    CHECK(sim.occupied >= base.occupied - 0.25);
    CHECK(sim.occupied >= 0.5);
    CHECK(sim.classes >= 0.6);
  }
  checkSharedEqualsMerge(fast.out, {1, 2});
}

TEST_CASE("a process started by hand with --clock topic follows a 10x mission's clock, without it its own",
          "[integration][mission][simtime]") {
  const std::string out = "/tmp/helimap_it_handclock_" + std::to_string(::getpid());
  fs::remove_all(out);
  // vehicle 1's nav source lingers (120 s at 10x) so that the mission, and its clock, outlast the two hand-started
  // nav sources: its flight is over in ~3 s, and on a loaded machine the hand-started ones take longer than the
  // 2 s drain to join under DDS Security
  std::string text = missionText("[1]");
  text = std::regex_replace(text, std::regex(R"("start_delay_s=1.5"\])"), R"("start_delay_s=1.5", "linger_s=1200"])");
  REQUIRE(text.find("linger_s=1200") != std::string::npos);
  testing::Mission m(testing::writeFile("mhand.yaml", text), {"--speed", "10"}, out);
  helimap_msg_MissionClock clock{};
  REQUIRE(testing::waitForSample<helimap_msg_MissionClock>(
      m.participant(), dds::topics::kClock,
      [&](const helimap_msg_MissionClock& c) {
        clock = c;
        return c.mission_ns > 0;
      },
      30s));
  REQUIRE(clock.speed == 10.0);
  // vehicle 2's nav source, which the mission does not run, started by hand with an identity of the mission's PKI
  const std::string id = testing::missionIdentity(testing::defaultPaths(), out, "hand-nav2", "vehicle:2");
  REQUIRE_FALSE(id.empty());
  // it hovers for an hour of mission time, so that it publishes poses whenever it joins: with --clock topic it
  // joins a mission tens of seconds in, past the end of a short flight, which it would answer with its one last pose
  const std::string hover = testing::writeFile("hand-hover.yaml",
                                               "start: [40, 8, -1.0]\nsteps:\n  - takeoff: {altitude_m: 9, speed_mps: "
                                               "3}\n  - hover: {duration_s: 3600}\n  - land: {speed_mps: 3}\n");
  // how far its stamps are from the mission's clock when a sample of it arrives
  const auto offset_s = [&](bool follow) {
    std::vector<std::string> argv{testing::binDir() + "/helimap-nav-source",
                                  "--config",
                                  "config/nav_source.yaml",
                                  "--vehicle-id",
                                  "2",
                                  "--set",
                                  "flight_plan=" + hover};
    if (follow) argv.insert(argv.end(), {"--clock", "topic"});
    testing::Process::Options po;
    po.env = {{"HELIMAP_IDENTITY", id}};
    po.cwd = testing::srcDir();
    testing::Process nav(argv, po);
    double off = 1e9;
    const bool got = testing::waitForSample<helimap_msg_NavState>(
        m.participant(), dds::topics::kNavState,
        [&](const helimap_msg_NavState& s) {
          if (s.vehicle_id != 2) return false;
          const double real = static_cast<double>(runtime::realtimeNs() - clock.epoch_realtime_ns);
          off = (static_cast<double>(s.stamp_ns) - real * clock.speed) * 1e-9;
          return true;
        },
        20s);
    INFO(nav.output());
    CHECK(got);
    if (follow) CHECK(nav.output().find("mission clock from helimap/clock") != std::string::npos);
    nav.stop();
    return off;
  };
  const double followed = offset_s(true), own = offset_s(false);
  std::cout << "hand-started nav source: stamps " << followed << " s from the mission clock with --clock topic, " << own
            << " s without" << std::endl;
  // a sample is at most ~0.1 s old when read (1 s of mission time at 10x); its own clock starts at 0
  // when it starts, while the mission is seconds (tens of mission seconds) in
  CHECK(std::abs(followed) < 1.5);
  CHECK(std::abs(own) > 5.0);
  m.stop();
}

TEST_CASE("a stepped mission: the clock stands between steps, every process stops at the step's end, then runs free",
          "[integration][mission][simtime]") {
  const std::string out = "/tmp/helimap_it_step_" + std::to_string(::getpid());
  fs::remove_all(out);
  testing::Mission m(testing::writeFile("mstep.yaml", missionText("[1]")), {"--speed", "10", "--step", "2.5"}, out);
  REQUIRE(m.waitForLog("stepped mission: the clock stands at 0", 30s));
  // the newest nav stamp seen, and the launcher's clock
  int64_t newest = -1;
  helimap_msg_MissionClock clock{};
  const auto watch = [&](std::chrono::milliseconds d) {
    testing::waitForSample<helimap_msg_NavState>(
        m.participant(), dds::topics::kNavState,
        [&](const helimap_msg_NavState& s) {
          newest = std::max<int64_t>(newest, s.stamp_ns);
          return false;
        },
        d);
    testing::waitForSample<helimap_msg_MissionClock>(
        m.participant(), dds::topics::kClock,
        [&](const helimap_msg_MissionClock& c) {
          clock = c;
          return true;
        },
        5s);
  };
  // standing at 0 (the flight starts at 1.5 s): no pose, the clock at most 0
  watch(2s);
  CHECK(newest < 0);
  CHECK(clock.stepped == 1);
  CHECK(clock.mission_ns <= 0);  // before the epoch (the processes start in real time) it is negative
  // one step: 2.5 mission seconds (0.25 s real at 10x), then it stands again at 2.5 s
  m.step();
  watch(2s);
  INFO(m.log().substr(m.log().size() > 4000 ? m.log().size() - 4000 : 0));
  CHECK(clock.until_mission_ns == 2'500'000'000LL);
  CHECK(clock.mission_ns == 2'500'000'000LL);
  CHECK(newest > 2'000'000'000LL);   // poses came up to the step's end...
  CHECK(newest <= 2'500'000'000LL);  // ... and none beyond it
  const int64_t after_one = newest;
  watch(1500ms);  // standing: nothing new
  CHECK(newest == after_one);
  // a second step: to 5 s
  m.step();
  watch(2s);
  CHECK(newest > 4'500'000'000LL);
  CHECK(newest <= 5'000'000'000LL);
  // free: the mission runs to its end and the launcher exits 0
  m.runFree();
  const int st = m.wait(180s);
  REQUIRE(st != -1);
  CHECK(WEXITSTATUS(st) == 0);
  CHECK(m.log().find("the clock runs free from mission time 5") != std::string::npos);
  checkSharedEqualsMerge(out, {1});
}

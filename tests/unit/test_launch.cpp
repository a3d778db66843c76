// The launcher's mission plan: parsing, validation, command lines and the
// restart policy, without starting a process.
#include "log_mux.hpp"
#include "mission.hpp"
#include "status_line.hpp"
#include "summary.hpp"

#include <catch2/catch.hpp>

#include <sys/wait.h>

#include <fstream>

using namespace helimap::launch;

namespace {
std::string write(const std::string& name, const std::string& text) {
  const std::string p = "/tmp/helimap_launch_test_" + name;
  std::ofstream(p) << text;
  return p;
}
const char* kMission =
    "name: t\nvehicles: [1, 2]\nrestart: {max_restarts: 2, backoff_s: 0.5, backoff_max_s: 1.5}\n"
    "site:\n  - {name: map_merger, exe: helimap-map-merger, config: config/map_merger.yaml, set: "
    "[\"state_dir={out}/state\"]}\n"
    "per_vehicle:\n  - {name: local_mapper, exe: helimap-local-mapper, set: [\"frames_dir={out}/f/heli{vehicle}\"], "
    "ends_mission: true}\n"
    "  - {name: vehicle, exe: /opt/x/helimap-container, args: [--components, \"local_mapper,global_mapper\", --set, "
    "\"global_mapper.state_dir={out}/s{vehicle}\"]}\n";
}  // namespace

TEST_CASE("mission plan: every process with its command line, site first, {vehicle} and {out} substituted",
          "[unit][launch]") {
  const auto m = loadMission(write("ok.yaml", kMission));
  CHECK(m.vehicles == std::vector<int>{1, 2});
  CHECK(m.max_restarts == 2);
  const auto p = plan(m, "/bin/dir", "/out", [](const std::string& f) { return f != "/bin/dir/helimap-map-merger"; });
  REQUIRE(p.size() == 5);
  CHECK(p[0].label == "map_merger");
  // not in bin_dir: left for PATH
  CHECK(p[0].argv == std::vector<std::string>{"helimap-map-merger", "--config", "config/map_merger.yaml", "--set",
                                              "state_dir=/out/state"});
  CHECK(p[1].label == "local_mapper.1");
  CHECK(p[1].argv == std::vector<std::string>{"/bin/dir/helimap-local-mapper", "--vehicle-id", "1", "--set",
                                              "frames_dir=/out/f/heli1"});
  CHECK(p[4].label == "vehicle.2");
  CHECK(p[4].argv.back() == "global_mapper.state_dir=/out/s2");
  CHECK(p[4].argv[0] == "/opt/x/helimap-container");
}

TEST_CASE("mission plan: bad files name the file and the key", "[unit][launch]") {
  auto fails = [](const std::string& text, const std::string& what) {
    const std::string f = write("bad.yaml", text);
    CHECK_THROWS_WITH(loadMission(f), Catch::Contains(what) && Catch::Contains(f));
  };
  fails("name: t\nsite: [{name: a, exe: x}]\nbogus: 1\n", "bogus");
  fails("name: t\nvehicles: [1, 1]\nper_vehicle: [{name: a, exe: x}]\n", "listed twice");
  fails("name: t\nsite: [{name: a, exe: x}, {name: a, exe: y}]\n", "used twice");
  fails("name: t\nsite: [{name: a, exe: x}]\nrestart: {max_restarts: -1}\n", "max_restarts");
  fails("name: t\nsite: [{name: a, exe: x}]\nstop_timeout_s: 0\n", "stop_timeout_s");
  fails("name: t\nsite: [{name: a b, exe: x}]\n", "non-empty word");
  fails("name: t\n", "no processes");
  fails("? [a, b]\n: 1\nsite: [{name: a, exe: x}]\n", "plain word");
  fails("name: [\n", "not valid YAML");
  fails("name: t\nsite: [{name: a, exe: x}]\nspeed: 0\n", "speed");
  fails("name: t\nsite: [{name: a, exe: x}]\nspeed: 1000\n", "[1, 100]");
  fails("name: t\nsite: [{name: a, exe: x}]\nspeed: 0.5\n", "[1, 100]");
  fails("name: t\nsite: [{name: a, exe: x}]\nspeed: fast\n", "speed");
  CHECK(loadMission(write("fast.yaml", "name: t\nsite: [{name: a, exe: x}]\nspeed: 10\n")).speed == 10.0);
  CHECK(loadMission(write("real.yaml", "name: t\nsite: [{name: a, exe: x}]\n")).speed == 1.0);
  CHECK_THROWS_WITH(loadMission("/nonexistent/m.yaml"), Catch::Contains("cannot open"));
}

TEST_CASE("restart policy: a clean exit finishes, a crash restarts with doubling backoff up to the limit",
          "[unit][launch]") {
  const auto m = loadMission(write("ok2.yaml", kMission));
  const ProcessSpec& s = m.processes[0];
  const int crash = 9;            // killed by SIGKILL
  const int clean = 0;            // exit 0
  const int bad_config = 2 << 8;  // exit 2
  CHECK(decideExit(clean, false, 30, 0, m, s, 0.5).kind == ExitDecision::Kind::kFinished);
  CHECK(decideExit(crash, true, 30, 0, m, s, 0.5).kind == ExitDecision::Kind::kStopped);
  auto d = decideExit(crash, false, 30, 0, m, s, 0.5);
  CHECK(d.kind == ExitDecision::Kind::kRestart);
  CHECK(d.delay_s == 0.5);
  CHECK(d.next_backoff_s == 1.0);
  CHECK(d.how.find("signal 9") != std::string::npos);
  d = decideExit(crash, false, 30, 1, m, s, 1.0);
  CHECK(d.next_backoff_s == 1.5);  // capped at backoff_max_s
  CHECK(decideExit(crash, false, 30, 2, m, s, 1.5).kind == ExitDecision::Kind::kGiveUp);
  CHECK(decideExit(bad_config, false, 1, 0, m, s, 0.5).kind == ExitDecision::Kind::kCannotStart);
  CHECK(decideExit(bad_config, false, 60, 0, m, s, 0.5).kind == ExitDecision::Kind::kRestart);  // ran a while: a crash
  ProcessSpec no = s;
  no.restart = false;
  CHECK(decideExit(crash, false, 30, 0, m, no, 0.5).kind == ExitDecision::Kind::kGiveUp);
}

TEST_CASE("log mux: whole lines only, prefixed, across reads, the rest at the end", "[unit][launch]") {
  LineMux mux;
  CHECK(mux.feed("a.1", "hel", 3).empty());
  const auto l = mux.feed("a.1", "lo\nwor", 6);
  REQUIRE(l.size() == 1);
  CHECK(l[0] == "[a.1] hello");
  CHECK(mux.feed("b", "x\ny\n", 4) == std::vector<std::string>{"[b] x", "[b] y"});
  CHECK(mux.flush("a.1") == std::vector<std::string>{"[a.1] wor"});
  CHECK(mux.flush("a.1").empty());
}

TEST_CASE("summary: one entry per process", "[unit][launch]") {
  const std::string j = summaryJson("m", 1.5, {{"a.1", 1, 0.5, 0.25, 1024, "stopped"}});
  CHECK(j.find("\"name\": \"a.1\", \"restarts\": 1") != std::string::npos);
  CHECK(j.find("\"state\": \"stopped\"") != std::string::npos);
  CHECK(j.find("security") == std::string::npos);
  CHECK(summaryJson("m", 1, {}, "[]", 1).find("\"security\": true") != std::string::npos);
  CHECK(summaryJson("m", 1, {}, "[]", 0).find("\"security\": false") != std::string::npos);
}

TEST_CASE("status line: rates, map sizes, delta age and the lock holder at a glance") {
  Glance g;
  CHECK_THAT(g.line(0, 0), Catch::Contains("lock free"));
  g.driverSamples(2, 1000, 10.0);
  g.driverSamples(2, 1500, 11.0);  // 500 samples in 1 s
  g.vehicleLeaves(2, 36309);
  g.deltasApplied(2, 7, 11.0);
  g.sharedLeaves(1250000);
  g.lock(2);
  const std::string s = g.line(41.25, 12.5);
  INFO(s);
  CHECK_THAT(s, Catch::Contains("t   41.2 s"));
  CHECK_THAT(s, Catch::Contains("heli2   500/s 36.3k lv delta 1.5 s ago"));
  CHECK_THAT(s, Catch::Contains("shared 1.2M lv"));
  CHECK_THAT(s, Catch::Contains("lock heli2"));
  g.deltasApplied(2, 7, 20.0);  // no new delta: the age grows
  CHECK_THAT(g.line(50, 20.0), Catch::Contains("delta 9.0 s ago"));
  g.lock(0);
  CHECK_THAT(g.line(50, 20.0), Catch::Contains("lock free"));
}

TEST_CASE("latency table: per vehicle stamp -> local and stamp -> shared from the components' counters",
          "[unit][launch]") {
  LatencyTable t;
  CHECK(t.empty());
  t.localMapper(2, "latency_p50_us", 2400);
  t.localMapper(2, "latency_p99_us", 4800);
  t.localMapper(2, "latency_max_us", 51000);
  t.localMapper(2, "hits", 99);  // not a latency: ignored
  t.merger("stamp_to_shared_p99_us_v2", 165000);
  t.merger("stamp_to_shared_p99_us_v3", 150000);
  t.merger("stamp_to_shared_p99_us_vx", 1);  // malformed vehicle: ignored
  t.merger("stamp_to_shared_p99_us_v", 1);
  REQUIRE(t.rows().size() == 2);
  CHECK(t.rows().at(2).local_ms[1] == Approx(4.8));
  CHECK(t.rows().at(2).shared_ms[1] == Approx(165));
  CHECK(t.rows().at(3).local_ms[0] < 0);  // never reported
  const auto l = t.lines();
  REQUIRE(l.size() == 2);
  CHECK_THAT(l[0], Catch::Contains("heli2  stamp -> local map p50 2.40 ms p99 4.80 ms max 51 ms"));
  CHECK_THAT(l[0], Catch::Contains("stamp -> shared map p50 - p99 165 ms"));
  const std::string j = summaryJson("m", 1.0, {}, t.json());
  CHECK_THAT(j,
             Catch::Contains("\"latency\": [{\"vehicle\": 2, \"stamp_to_local_ms\": {\"p50\": 2.400, \"p99\": 4.800"));
  CHECK_THAT(j, Catch::Contains("{\"vehicle\": 3, \"stamp_to_local_ms\": {\"p50\": null"));
}

TEST_CASE("mission security: on by default, roles per process, off only when the mission says so",
          "[unit][launch][security]") {
  const auto m = loadMission(write("sec.yaml", kMission));
  CHECK(m.security);
  CHECK(m.pki_days == 30);
  const auto p = plan(m, "/bin/dir", "/out", [](const std::string&) { return true; });
  CHECK(identityRole(m, p[0]) == "merger");     // helimap-map-merger
  CHECK(identityRole(m, p[1]) == "vehicle:1");  // local_mapper.1
  CHECK(identityRole(m, p[4]) == "vehicle:2");  // the container of vehicle 2
  const std::string extra = std::string(kMission) + "  \nsecurity: {enabled: false, pki_dir: /keys, days: 7}\n";
  const auto off = loadMission(write("sec_off.yaml", extra));
  CHECK_FALSE(off.security);
  CHECK(off.pki_dir == "/keys");
  CHECK(off.pki_days == 7);
  auto withSite = [](const std::string& entry) {
    return std::string("name: t\nvehicles: [1]\nsite:\n  - ") + entry +
           "\nper_vehicle:\n  - {name: n, exe: helimap-nav-source}\n";
  };
  const auto g = loadMission(write("sec_g.yaml", withSite("{name: ground, exe: helimap-ground}")));
  CHECK(identityRole(g, plan(g, "/b", "/o", [](const std::string&) { return true; })[0]) == "reader");
  const auto r = loadMission(write("sec_r.yaml", withSite("{name: m2, exe: my-merger, role: merger}")));
  CHECK(identityRole(r, plan(r, "/b", "/o", [](const std::string&) { return true; })[0]) == "merger");
  const auto pl =
      loadMission(write("sec_p.yaml", withSite("{name: planner, exe: helimap-planner, args: [--vehicle-id, \"2\"]}")));
  CHECK(identityRole(pl, plan(pl, "/b", "/o", [](const std::string&) { return true; })[0]) == "vehicle:2");
  // as the process parses it: "02" is vehicle 2
  const auto p02 = loadMission(
      write("sec_p02.yaml", withSite("{name: planner, exe: helimap-planner, args: [--vehicle-id, \"02\"]}")));
  CHECK(identityRole(p02, plan(p02, "/b", "/o", [](const std::string&) { return true; })[0]) == "vehicle:2");
  const auto rep = loadMission(write("sec_rep.yaml", withSite("{name: replica, exe: helimap-map-replica}")));
  CHECK(identityRole(rep, plan(rep, "/b", "/o", [](const std::string&) { return true; })[0]) == "replica");
  CHECK_THROWS_WITH(loadMission(write("sec_bad.yaml", withSite("{name: m2, exe: x, role: admin}"))),
                    Catch::Contains("role"));
  CHECK_THROWS_WITH(loadMission(write("sec_bad2.yaml", std::string(kMission) + "security: {enabled: maybe}\n")),
                    Catch::Contains("security.enabled"));
  CHECK_THROWS_WITH(loadMission(write("sec_bad3.yaml", std::string(kMission) + "security: {days: 0}\n")),
                    Catch::Contains("security.days"));
}

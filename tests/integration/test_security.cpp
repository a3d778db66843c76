// DDS Security over real processes on loopback: identities made by helimap-pki,
// a secured map merger, and the attacks of docs/security.md — each must reach
// 0 samples into the shared map, and the saved shared map must hold exactly
// what the one authorised vehicle wrote. (Cyclone 0.10 allows one secured
// participant per process, so every peer here is its own process.)
#include "helpers.hpp"

#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"
#include "helimap/io/map_files.hpp"

#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;

namespace {
std::string tmp(const std::string& name) {
  return "/tmp/helimap_it_" + std::to_string(::getpid()) + "_" + name;
}

void sh(const std::string& cmd) {
  INFO(cmd);
  REQUIRE(std::system(cmd.c_str()) == 0);
}

// A deployment's PKI and a rogue one (another identity CA and permissions CA).
struct Pki {
  std::string dir = tmp("pki"), rogue = tmp("rogue");
  Pki() {
    std::filesystem::remove_all(dir);
    std::filesystem::remove_all(rogue);
    const std::string tool = testing::binDir() + "/helimap-pki";
    sh(tool + " mission " + dir + " merger=merger heli1=vehicle:1 heli2=vehicle:2 observer=reader >/dev/null");
    sh(tool + " mission " + rogue + " heli1=vehicle:1 >/dev/null");
  }
  [[nodiscard]] std::string id(const std::string& name) const { return dir + "/identities/" + name; }
};

std::string readAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A probe run to its end: its output.
std::string probe(const std::vector<std::string>& args, const std::string& identity, int vehicle) {
  std::vector<std::string> argv{testing::binDir() + "/helimap-test-probe"};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<std::pair<std::string, std::string>> env{{"HELIMAP_PROBE_VEHICLE", std::to_string(vehicle)}};
  if (!identity.empty()) env.emplace_back("HELIMAP_IDENTITY", identity);
  Child c(argv, env);
  c.wait(40s);
  return c.output();
}

// The merger's reject and other counters, from its Diagnostics.
std::map<std::string, uint64_t> mergerCounters(dds::Reader<helimap_msg_Diagnostics>& r) {
  std::map<std::string, uint64_t> out;
  r.take([&](const helimap_msg_Diagnostics& d, const dds_sample_info_t&) {
    if (!d.component || std::string(d.component) != "map_merger") return;
    for (const auto& c : dds::view<helimap_msg_Counter>(d.rejected))
      if (c.name) out[std::string("rejected.") + c.name] = c.value;
    for (const auto& c : dds::view<helimap_msg_Counter>(d.counters))
      if (c.name) out[c.name] = c.value;
    out["samples_in"] = d.samples_in;
  });
  return out;
}
}  // namespace

TEST_CASE("security: helimap-pki makes two different CAs, signed documents and refuses bad input",
          "[integration][security]") {
  Pki pki;
  // the identity CA and the permissions CA are different keys (CVE-2023-24011)
  CHECK(readAll(pki.dir + "/ca/identity_ca.pem") != readAll(pki.dir + "/ca/permissions_ca.pem"));
  const std::string perm = readAll(pki.id("heli1") + "/permissions.xml");
  CHECK(perm.find("<partition>vehicle/1</partition>") != std::string::npos);
  CHECK(perm.find("helimap/lock/grant") == std::string::npos);  // a vehicle may not write grants
  CHECK(perm.find("<subject_name>CN=heli1,O=helimap</subject_name>") != std::string::npos);
  CHECK(readAll(pki.dir + "/ca/governance.xml").find("<allow_unauthenticated_participants>false") != std::string::npos);
  // re-runnable: the same call keeps every key
  const std::string key = readAll(pki.id("heli1") + "/key.pem");
  sh(testing::binDir() + "/helimap-pki mission " + pki.dir + " heli1=vehicle:1 >/dev/null");
  CHECK(readAll(pki.id("heli1") + "/key.pem") == key);
  const std::string tool = testing::binDir() + "/helimap-pki";
  CHECK(std::system((tool + " identity " + pki.dir + " 'bad name' reader 2>/dev/null").c_str()) != 0);
  CHECK(std::system((tool + " identity " + pki.dir + " x vehicle:abc 2>/dev/null").c_str()) != 0);
  CHECK(std::system((tool + " identity " + pki.dir + " x admin 2>/dev/null").c_str()) != 0);
  CHECK(std::system((tool + " identity /nonexistent x reader 2>/dev/null").c_str()) != 0);
}

TEST_CASE("security: a secured merger takes the authorised vehicle's delta and refuses every attack",
          "[integration][security]") {
  Pki pki;
  const std::string state = tmp("sec_state");
  std::filesystem::remove_all(state);
  Child merger(
      {testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state},
      {{"HELIMAP_IDENTITY", pki.id("merger")}});
  REQUIRE(merger.waitFor("active", 20s));
  CHECK(merger.output().find("DDS Security on") != std::string::npos);

  // the control: vehicle 1 with its own identity, through the lock, is applied (ack 0)
  const std::string ok = probe({"delta", "1", "500"}, pki.id("heli1"), 1);
  INFO(ok);
  REQUIRE(ok.find("ack 0") != std::string::npos);

  // 1. no identity at all: never matches, so never granted
  const std::string none = probe({"delta", "1", "3000"}, "", 0);
  CHECK(none.find("no grant") != std::string::npos);
  CHECK(probe({"raw-delta", "1"}, "", 0).find("no reader") != std::string::npos);

  // 2. an identity of another CA (its own permissions CA too): the handshake fails
  const std::string rogue = probe({"delta", "1", "3000"}, pki.rogue + "/identities/heli1", 1);
  CHECK(rogue.find("no grant") != std::string::npos);

  // 3. vehicle 2's identity claiming vehicle 1: it cannot write in vehicle/1 ...
  const std::string part = probe({"raw-delta", "1"}, pki.id("heli2"), 1);
  CHECK(part.find("refused: ") != std::string::npos);
  CHECK(part.find("Not Allowed By Security") != std::string::npos);
  // ... and from its own partition the merger refuses the claim (counted, no grant, no ack)
  CHECK(probe({"delta", "1", "3000"}, pki.id("heli2"), 2).find("no grant") != std::string::npos);
  CHECK(probe({"raw-delta", "1"}, pki.id("heli2"), 2).find("sent") != std::string::npos);

  // 4. a vehicle identity writing a grant: refused at once
  const std::string grant = probe({"write-grant"}, pki.id("heli2"), 2);
  CHECK(grant.find("refused: ") != std::string::npos);
  CHECK(probe({"write-grant"}, pki.id("merger"), 0).find("allowed") != std::string::npos);  // the control

  // 5. a permissions document edited after signing (vehicle/2 -> vehicle/1): refused
  const std::string forged = tmp("forged");
  std::filesystem::remove_all(forged);
  std::filesystem::copy(pki.id("heli2"), forged);
  sh("sed -i 's#vehicle/2#vehicle/1#g' " + forged + "/permissions.p7s");
  const std::string f = probe({"raw-delta", "1"}, forged, 1);
  CHECK(f.find("refused: ") != std::string::npos);
  // 6. a governance document edited after signing (unauthenticated participants allowed): refused
  std::filesystem::remove_all(forged);
  std::filesystem::copy(pki.id("heli1"), forged);
  sh("sed -i 's#<allow_unauthenticated_participants>false#<allow_unauthenticated_participants>true#' " + forged +
     "/governance.p7s");
  CHECK(probe({"delta", "1", "3000"}, forged, 1).find("refused: ") != std::string::npos);

  // 7. an expired certificate, signed by the right CA: refused
  std::filesystem::remove_all(forged);
  std::filesystem::copy(pki.id("heli1"), forged);
  const std::string ca = pki.dir + "/ca";
  sh("cd " + forged + " && openssl req -new -key key.pem -subj /O=helimap/CN=heli1 -out c.csr 2>/dev/null && " +
     "printf '[ca]\\ndefault_ca=x\\n[x]\\ndatabase=" + forged + "/i.txt\\nnew_certs_dir=" + forged +
     "\\ndefault_md=sha256\\npolicy=p\\nserial=" + forged +
     "/serial\\n[p]\\nCN=supplied\\n' > ca.cnf && : > i.txt && " +
     "echo 1000 > serial && openssl ca -batch -config ca.cnf -cert " + ca + "/identity_ca.pem -keyfile " + ca +
     "/identity_ca.key -startdate 20200101000000Z -enddate 20200201000000Z -in c.csr -out cert.pem 2>/dev/null");
  REQUIRE(std::system(("openssl x509 -in " + forged + "/cert.pem -noout -checkend 0 >/dev/null").c_str()) != 0);
  CHECK(probe({"delta", "1", "3000"}, forged, 1).find("refused: ") != std::string::npos);

  // the refusals the merger itself sees are counted in its Diagnostics
  {
    // the test's own participant: one secured reader (the observer identity)
    setenv("HELIMAP_IDENTITY", pki.id("observer").c_str(), 1);
    dds::Participant p = dds::processParticipant(static_cast<dds_domainid_t>(testing::testDomain()), 0);
    unsetenv("HELIMAP_IDENTITY");
    dds::Subscription<helimap_msg_Diagnostics> diag(p, dds::topics::kDiagnostics, dds::Qos::diagnostics());
    std::map<std::string, uint64_t> c;
    dds::waitFor(
        [&] {
          for (const auto& [k, v] : mergerCounters(diag)) c[k] = v;
          return c["rejected.lock_request_wrong_vehicle"] > 0 && c["rejected.delta_wrong_vehicle"] > 0 &&
                 c["dds_security_handshake_failed"] > 0;
        },
        10s);
    CHECK(c["dds_security_handshake_failed"] >= 1);  // the rogue CA's identity, seen by the merger
    CHECK(c["rejected.lock_request_wrong_vehicle"] >= 1);
    CHECK(c["rejected.delta_wrong_vehicle"] >= 1);
    CHECK(c["leaves_applied"] == 1);  // the control's one leaf, nothing else
  }
  REQUIRE(WEXITSTATUS(merger.stop()) == 0);
  // the saved shared map, cell for cell: the control's leaf (500) and nothing else
  const core::KdTree saved = io::loadAnyMap(state + "/shared.hmap");
  size_t known = 0;
  saved.forEachLeaf([&](const core::Leaf& l) {
    if (l.value == 0) return;
    ++known;
    CHECK(l.value == 500);
    CHECK(l.box.lo.minCoeff() >= -1e-6);
    CHECK(l.box.hi.maxCoeff() <= 0.5 + 1e-6);
  });
  CHECK(known >= 1);
}

TEST_CASE("security: the merger refuses a hostile delta of an authorised vehicle, with its reason",
          "[integration][security]") {
  // allowed identity, hostile content: the partition check passes, the limits do not
  Pki pki;
  const std::string state = tmp("sec_state2");
  std::filesystem::remove_all(state);
  Child merger(
      {testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state,
       "--set", "limits.site_extent_m=40", "--set", "limits.max_leaves=2", "--set", "max_leaves_per_s=0.001"},
      {{"HELIMAP_IDENTITY", pki.id("merger")}});
  REQUIRE(merger.waitFor("active", 20s));
  // a box of +-50 m (beyond the site's 40 m) under a real lease: DELTA_INVALID (4), not applied
  CHECK(probe({"raw-delta", "1"}, pki.id("heli1"), 1).find("sent") != std::string::npos);
  REQUIRE(merger.waitFor("leaf_outside_site", 10s));
  // the leaves-per-second budget (2 leaves, refilled at 0.001/s): a 1-leaf delta is applied, the same
  // again is a duplicate (its leaf still counts), a third is refused until the budget refills
  CHECK(probe({"delta", "1", "0"}, pki.id("heli1"), 1).find("ack 0") != std::string::npos);
  CHECK(probe({"delta", "1", "0"}, pki.id("heli1"), 1).find("ack 1") != std::string::npos);
  CHECK(probe({"delta", "1", "0"}, pki.id("heli1"), 1).find("ack 4") != std::string::npos);
  CHECK(merger.waitFor("rate_limited", 5s));
  REQUIRE(WEXITSTATUS(merger.stop()) == 0);
  REQUIRE(std::filesystem::exists(state + "/shared.hmap"));  // saved at shutdown, empty or not
  size_t known = 0;
  io::loadAnyMap(state + "/shared.hmap").forEachLeaf([&](const core::Leaf& l) { known += l.value != 0; });
  CHECK(known == 0);
}

TEST_CASE("security: a hostile peer with a vehicle's identity crashes nothing and changes no map",
          "[integration][security][slow]") {
  // a secured mission with no flight (no scanner, no nav source): any leaf in any map came from the attacker
  const std::string out = tmp("hostile");
  std::filesystem::remove_all(out);
  const std::string pki = out + "/pki";
  sh(testing::binDir() + "/helimap-pki mission " + pki + " hostile=vehicle:1 observer=reader >/dev/null");
  const std::string mission = testing::writeFile(
      "hostile.yaml",
      "name: hostile\nvehicles: [1]\ndds: config/dds/loopback.xml\nmax_duration_s: 40\ndrain_s: 0.5\n"
      "site:\n"
      "  - {name: map_merger, exe: helimap-map-merger, config: config/map_merger.yaml, set: "
      "[\"state_dir={out}/state\"]}\n"
      "  - {name: ground, exe: helimap-ground, set: [\"port=0\"]}\n"
      "per_vehicle:\n"
      "  - {name: global_mapper, exe: helimap-global-mapper, config: config/global_mapper.yaml, set: "
      "[\"state_dir={out}/state\"]}\n"
      "  - {name: local_mapper, exe: helimap-local-mapper, config: config/local_mapper.yaml, set: "
      "[\"frames_dir={out}/frames\"]}\n"
      "  - {name: position_fix, exe: helimap-position-fix, set: [\"always=true\"]}\n"
      // a nav source that fuses fixes, hovering on the ground (no laser: still no map)
      "  - {name: nav_source, exe: helimap-nav-source, config: config/nav_source.yaml, set: "
      "[\"flight_plan=tests/data/hover.yaml\", \"fuse_fixes=true\", \"exit_at_end=false\"]}\n");
  Child l({testing::binDir() + "/helimap-launch", mission, "--out", out});
  REQUIRE(l.waitFor("local_mapper.1: active", 30s));
  // the test watches the components' Diagnostics with an identity of the mission's PKI
  dds::Participant p(static_cast<dds_domainid_t>(testing::testDomain()),
                     dds::Identity::fromDirectory(pki + "/identities/observer"), dds::Partitions::site());
  dds::Subscription<helimap_msg_Diagnostics> diag(p, dds::topics::kDiagnostics, dds::Qos::diagnostics());
  Child h({testing::binDir() + "/helimap-test-probe", "hostile", "1", "15"},
          {{"HELIMAP_IDENTITY", pki + "/identities/hostile"}, {"HELIMAP_PROBE_VEHICLE", "1"}});
  std::map<std::string, std::map<std::string, uint64_t>> rejected;  // component -> reason -> count
  auto pump = [&] {
    diag.take([&](const helimap_msg_Diagnostics& d, const dds_sample_info_t&) {
      if (!d.component) return;
      for (const auto& c : dds::view<helimap_msg_Counter>(d.rejected))
        if (c.name) rejected[d.component][c.name] = c.value;
      for (const auto& c : dds::view<helimap_msg_Counter>(d.counters))
        if (c.name && std::string(c.name) == "snapshot_requests_rate_limited")
          rejected[d.component]["snapshot_rate_limited"] = c.value;
    });
  };
  while (h.wait(100ms) == -1) pump();
  INFO(h.output());
  REQUIRE(h.output().find("hostile done") != std::string::npos);
  for (int k = 0; k < 30; ++k) {
    pump();
    std::this_thread::sleep_for(100ms);
  }
  // every process is still running: none crashed or was restarted
  l.signal(SIGINT);
  const int st = l.wait(60s);
  const std::string log = l.output();
  INFO(log.substr(log.size() > 5000 ? log.size() - 5000 : 0));
  REQUIRE(st != -1);
  CHECK(log.find("; restart") == std::string::npos);
  CHECK(log.find("killed by signal") == std::string::npos);
  CHECK(log.find("fatal") == std::string::npos);
  // every class of hostile sample was refused and counted where it arrived
  auto any = [&](const std::string& comp, const std::string& prefix) {
    for (const auto& [k, v] : rejected[comp])
      if (k.rfind(prefix, 0) == 0 && v > 0) return true;
    return false;
  };
  CHECK(any("local_mapper", "scan_"));
  CHECK(any("local_mapper", "nav_"));
  CHECK(any("global_mapper", "snapshot_"));
  CHECK(any("map_merger", "delta_wrong_vehicle"));
  CHECK(any("map_merger", "lock_request_wrong_vehicle"));
  CHECK(any("map_merger", "lock_release_wrong_vehicle"));
  CHECK(any("ground_station", "nav_wrong_vehicle"));
  CHECK(any("ground_station", "diagnostics_bad_text"));             // a 10 kB name or message
  CHECK(any("ground_station", "diagnostics_too_many_counters"));    // 5000 counters
  CHECK(any("ground_station", "diagnostics_bad_counter"));          // counters without a name
  CHECK(any("ground_station", "diagnostics_too_many_components"));  // past 32 made-up components
  CHECK(any("map_merger", "snapshot_rate_limited"));                // 50 snapshot requests a second from one writer
  CHECK(any("position_fix", "scan_"));
  CHECK(any("position_fix", "nav_"));
  CHECK(any("position_fix", "bad_fix_correction"));  // NaN or 1e30 in NavState.fix_correction_ned_m
  CHECK(any("nav_source", "bad_fix"));               // NaN offsets, negative or NaN covariances
  // no map holds anything: the shared map and vehicle 1's map, leaf for leaf
  for (const std::string f : {"/state/shared.hmap", "/state/vehicle1.hmap"}) {
    INFO(f);
    REQUIRE(std::filesystem::exists(out + f));  // both save at shutdown
    size_t known = 0;
    io::loadAnyMap(out + f).forEachLeaf([&](const core::Leaf& leaf) { known += leaf.value != 0; });
    INFO(f);
    CHECK(known == 0);
  }
}

TEST_CASE("security: a revoked identity is refused by a merger that holds the new revocation list",
          "[integration][security]") {
  Pki pki;
  const std::string tool = testing::binDir() + "/helimap-pki";
  // the attacker keeps a copy of vehicle 1's folder from before the revocation, without the list
  const std::string stolen = tmp("stolen");
  std::filesystem::remove_all(stolen);
  std::filesystem::copy(pki.id("heli1"), stolen);
  std::filesystem::remove(stolen + "/crl.pem");
  sh(tool + " revoke " + pki.dir + " heli1 >/dev/null");
  CHECK(readAll(pki.id("merger") + "/crl.pem") == readAll(pki.dir + "/ca/identity_crl.pem"));
  const std::string state = tmp("sec_state3");
  std::filesystem::remove_all(state);
  Child merger(
      {testing::binDir() + "/helimap-map-merger", "--config", "config/map_merger.yaml", "--set", "state_dir=" + state},
      {{"HELIMAP_IDENTITY", pki.id("merger")}});
  REQUIRE(merger.waitFor("active", 20s));
  // the revoked folder itself (with the new list) does not start; the stolen copy is refused in the handshake
  CHECK(probe({"delta", "1", "3000"}, pki.id("heli1"), 1).find("refused: ") != std::string::npos);
  CHECK(probe({"delta", "1", "3000"}, stolen, 1).find("no grant") != std::string::npos);
  CHECK(merger.waitFor("certificate revoked", 10s));
  // vehicle 2, not revoked, still works
  CHECK(probe({"delta", "2", "500"}, pki.id("heli2"), 2).find("ack 0") != std::string::npos);
}

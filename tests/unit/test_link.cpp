// The vehicle -> site link under a budget: the planner's pieces (priority,
// coarse first, lossless in the end, robust to lost pieces), the token
// bucket, and the packed (zstd) form of the leaves.
#include "helimap/core/delta_client.hpp"
#include "helimap/core/link_budget.hpp"
#include "helimap/link/leaf_pack.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace helimap;
using core::Box;
using core::Vec3;

namespace {
core::KdTreeOptions treeOptions() {
  core::KdTreeOptions o;
  o.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
  o.min_cell_size_m = 0.5;
  o.add_mode = core::AddMode::kSet;
  o.merge_across_sign = false;
  return o;
}
// what the merger does with a piece: Set its leaves on the vehicle's mirror
void applyPiece(core::SharedMap& site, uint32_t vehicle, uint64_t& version, const std::vector<core::DeltaLeaf>& l) {
  REQUIRE(site.apply(vehicle, version, version + 1, l) == core::DeltaResult::kApplied);
  ++version;
}
}  // namespace

TEST_CASE("link: pieces under a small budget bring the site to the vehicle's map, with lost pieces too") {
  for (const bool lossy : {false, true}) {
    INFO((lossy ? "a third of the pieces lost" : "no loss"));
    core::KdTree vehicle(treeOptions());
    core::SharedMap site(treeOptions(), treeOptions());
    core::LinkBudgetOptions lo;
    lo.region_m = 8;
    core::LinkPlanner planner(lo);
    std::mt19937 rng(lossy ? 11 : 5);
    std::uniform_real_distribution<double> u(-60, 60);
    uint64_t version = 0, seq = 0;
    uint32_t marked = 0;
    size_t pieces = 0, lost = 0;
    auto step = [&](bool edit) {
      if (edit) {
        const Vec3 lo3(std::floor(u(rng)), std::floor(u(rng)), -std::floor(std::abs(u(rng)) / 6) - 1);
        vehicle.addBox({lo3, lo3 + Vec3(rng() % 3 ? 0.5 : 12, 0.5, 4)}, rng() % 4 ? 900 : -400);
        if (rng() % 7 == 0) vehicle.addBox({lo3 - Vec3(6, 6, 0), lo3 + Vec3(6, 6, 1)}, -300);  // swept free
        vehicle.conglomerate();
      }
      ++seq;
      vehicle.changedSince(marked, [&](const core::Leaf& l) { planner.mark(l.box, seq); });
      marked = vehicle.version();
      auto piece = planner.take(vehicle, Vec3(0, 0, -9), 200);
      ++pieces;
      if (lossy && rng() % 3 == 0) {
        planner.restore();  // lost on the link or refused: its regions are dirty again
        ++lost;
        return;
      }
      applyPiece(site, 1, version, piece.leaves);
      planner.commit();
    };
    for (int i = 0; i < 150; ++i) step(true);
    // the vehicle stops producing changes: the backlog drains
    int drain = 0;
    while ((planner.pending() || planner.inFlightRegions()) && drain < 5000) {
      step(false);
      ++drain;
    }
    CHECK_FALSE(planner.pending());
    INFO(pieces << " pieces, " << lost << " lost, drained in " << drain);
    CHECK(core::mergeOf({&vehicle}, site.shared().options()).sameFunction(site.shared()));
    if (lossy) CHECK(lost > 0);
  }
}

TEST_CASE("link: occupied changes near the vehicle go first, free space goes coarse first and is refined later") {
  core::KdTree t(treeOptions());
  core::LinkBudgetOptions lo;
  lo.region_m = 8;
  lo.near_vehicle_m = 10;
  core::LinkPlanner planner(lo);
  t.addBox({Vec3(0, 0, -16), Vec3(8, 8, -8)}, -500);          // free region, far
  t.addBox({Vec3(80, 80, -8), Vec3(80.5, 80.5, -7.5)}, 900);  // occupied, far
  t.addBox({Vec3(2, 2, -8), Vec3(2.5, 2.5, -7.5)}, 900);      // occupied, near
  t.changedSince(0, [&](const core::Leaf& l) { planner.mark(l.box, 1); });
  const Vec3 at(0, 0, -9);
  // one region per piece (max 1 leaf): the near occupied one first
  auto p1 = planner.take(t, at, 1);
  REQUIRE(p1.regions == 1);
  CHECK(p1.best_priority == 0);
  bool has_near = false;
  for (const auto& l : p1.leaves) has_near = has_near || (l.value == 900 && l.box.contains(Vec3(2.2, 2.2, -7.8)));
  CHECK(has_near);
  planner.commit();
  auto p2 = planner.take(t, at, 1);
  CHECK(p2.best_priority == 1);
  planner.commit();
  // then the free region, as one coarse box of its mean
  auto p3 = planner.take(t, at, 1);
  CHECK(p3.best_priority == 2);
  REQUIRE(p3.leaves.size() == 1);
  CHECK(p3.leaves[0].value < 0);
  CHECK(p3.coarse_regions == 1);
  planner.commit();
  CHECK(planner.pending());  // refined later
  auto p4 = planner.take(t, at, 100000);
  CHECK(p4.best_priority == 3);
  CHECK(p4.coarse_regions == 0);
  planner.commit();
  CHECK_FALSE(planner.pending());
  CHECK(planner.stats().coarse_sent >= 1);
}

TEST_CASE("link: the token bucket never lets the mean rate exceed the budget") {
  core::TokenBucket b(7200, 1.0);  // 57.6 kbit/s
  double sent = 0;
  int64_t t = 0;
  for (int i = 0; i < 6000; ++i) {  // 60 s in 10 ms steps, sending whenever allowed
    t += 10'000'000;
    b.refill(t);
    if (b.canSend()) {
      const double piece = 900 + (i % 7) * 300;  // pieces bigger than what is left are allowed once
      b.take(piece);
      sent += piece;
    }
  }
  const double budget = 7200 * 60.0 + 7200 * 1.0;  // the rate over 60 s plus one burst
  INFO("sent " << sent << " bytes, budget " << budget);
  CHECK(sent <= budget + 2400);  // at most one piece beyond what the bucket held
  CHECK(sent >= 0.95 * 7200 * 60.0);
}

TEST_CASE("link: packed leaves round-trip and bad packings are refused by name") {
  std::vector<core::DeltaLeaf> leaves;
  for (int i = 0; i < 5000; ++i) {
    const Vec3 lo(0.5 * (i % 40), 0.5 * ((i / 40) % 40), -0.5 * (i / 1600) - 1);
    leaves.push_back({Box{lo, lo + Vec3(0.5, 0.5, 0.5)}, i % 5 ? -405 : 847});
  }
  const auto packed = link::packLeaves(leaves);
  const double ratio = static_cast<double>(packed.size()) / (leaves.size() * link::kRecordBytes);
  INFO("ratio " << ratio);
  CHECK(ratio < 0.25);
  const auto back = link::unpackLeaves(packed, static_cast<uint32_t>(leaves.size()));
  REQUIRE(back.size() == leaves.size());
  for (size_t i = 0; i < leaves.size(); ++i) {
    REQUIRE(back[i].value == leaves[i].value);
    REQUIRE((back[i].box.lo - leaves[i].box.lo).norm() == 0);
    REQUIRE((back[i].box.hi - leaves[i].box.hi).norm() == 0);
  }
  CHECK_THROWS_WITH(link::unpackLeaves(packed, 4999), Catch::Contains("for 4999 leaves"));
  const std::vector<uint8_t> junk{1, 2, 3, 4, 5, 6, 7, 8};
  CHECK_THROWS_WITH(link::unpackLeaves(junk, 1), Catch::Contains("not a zstd frame"));
  CHECK_THROWS_WITH(link::unpackLeaves(packed, 1u << 30), Catch::Contains("more than"));
  auto cut = packed;
  cut.resize(cut.size() / 2);
  CHECK_THROWS_AS(link::unpackLeaves(cut, static_cast<uint32_t>(leaves.size())), link::PackError);
  std::mt19937 rng(1);
  for (int i = 0; i < 500; ++i) {
    auto bad = packed;
    bad[rng() % bad.size()] ^= static_cast<uint8_t>(1 + rng() % 255);
    try {
      const auto r = link::unpackLeaves(bad, static_cast<uint32_t>(leaves.size()));
      CHECK(r.size() == leaves.size());  // a flip zstd cannot see yields values, never a crash
    } catch (const link::PackError&) {
    }
  }
}

TEST_CASE("link: a piece applied whose ack was lost travels again under a new number and is not lost") {
  // the vehicle side as the global mapper runs it: DeltaClient + LinkPlanner, piece numbers from nextPiece()
  constexpr int64_t kMs = 1'000'000;
  core::KdTree vehicle(treeOptions());
  core::SharedMap site(treeOptions(), treeOptions());
  core::LockArbiter arbiter(1, 10'000 * kMs);
  core::DeltaClientOptions co;
  co.lease_ns = 1'000 * kMs;
  co.lock_timeout_ns = 2'000 * kMs;
  core::DeltaClient client(co, 1);
  core::LinkBudgetOptions lo;
  core::LinkPlanner planner(lo);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-60, 60);
  int64_t now = 0;
  uint32_t marked = 0;
  uint64_t seq = 0, lost_acks = 0, duplicates = 0;
  auto current = [&] {
    const auto a = core::MapVersion::unpack(client.acked());
    const uint32_t acked = a.incarnation == 1 ? a.tree : 0;
    return core::MapVersion{1, planner.pending() ? planner.nextPiece(acked) : acked};
  };
  auto onEvents = [&](const core::ClientActions& a) {
    for (auto e : a.events) {
      using E = core::ClientActions::Event;
      if (e == E::kApplied || e == E::kDuplicate) planner.commit();
      if (e == E::kDuplicate) ++duplicates;
      if (e == E::kAckTimeout || e == E::kGap || e == E::kStaleToken || e == E::kLeaseExpired || e == E::kInvalid)
        planner.restore();
    }
    if (a.release) arbiter.release(1, a.release->token, now);
  };
  for (int round = 0; round < 400; ++round) {
    now += 300 * kMs;
    if (round < 120) {
      const Vec3 p(std::floor(u(rng)), std::floor(u(rng)), -3);
      vehicle.addBox({p, p + Vec3(1, 0.5, 2)}, rng() % 3 ? 900 : -400);
      vehicle.conglomerate();
    }
    vehicle.changedSince(marked, [&](const core::Leaf& l) { planner.mark(l.box, ++seq); });
    marked = vehicle.version();
    arbiter.tick(now);
    auto t = client.tick(now, current());
    onEvents(t);
    if (!t.request) continue;
    const core::LockEvent* granted = nullptr;
    auto ev = arbiter.request(1, t.request->request_id, t.request->lease_ns, false, 0, now);
    for (const auto& e : ev)
      if (e.kind == core::LockEvent::Kind::kGranted) granted = &e;
    if (!granted) continue;
    auto g = client.onGrant({core::GrantStatus::kGranted, granted->request_id, granted->token}, now, current());
    if (!g.delta) continue;
    auto piece = planner.take(vehicle, Vec3(0, 0, -3), 60);
    planner.sentPiece(core::MapVersion::unpack(g.delta->version).tree);
    const auto ack = core::applyDelta(
        arbiter, site, {1, g.delta->seq, g.delta->token, g.delta->base_version, g.delta->version, piece.leaves}, now);
    if (rng() % 4 == 0) {  // the ack is lost: the client times out and puts the regions back
      ++lost_acks;
      continue;
    }
    onEvents(client.onAck({g.delta->seq, ack.result, ack.applied_version}, now));
  }
  INFO(lost_acks << " acks lost, " << duplicates << " duplicates");
  CHECK(lost_acks > 10);
  CHECK_FALSE(planner.pending());
  CHECK(core::mergeOf({&vehicle}, site.shared().options()).sameFunction(site.shared()));
}

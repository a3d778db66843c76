// The locking arbiter and the shared-map merge, as pure state machines.
#include "helimap/core/lock_arbiter.hpp"
#include "helimap/core/shared_map.hpp"
#include "helimap/core/shared_map_codec.hpp"

#include <catch2/catch.hpp>

#include <climits>
#include <limits>
#include <random>

using namespace helimap::core;

TEST_CASE("arbiter: first come first served, strictly increasing tokens, expiry and renewal", "[unit][arbiter]") {
  LockArbiter a(5, 10'000'000'000);
  auto ev = a.request(1, 1, 1'000'000'000, false, 0, 0);
  REQUIRE(ev.back().kind == LockEvent::Kind::kGranted);
  CHECK(ev.back().token == 5);
  ev = a.request(2, 1, 1'000'000'000, false, 0, 10);
  CHECK(ev.back().kind == LockEvent::Kind::kQueued);
  ev = a.request(3, 1, 1'000'000'000, false, 0, 20);
  CHECK(ev.back().queue_position == 2);
  CHECK(a.validate(1, 5, 500'000'000));
  CHECK_FALSE(a.validate(2, 5, 500'000'000));
  // renewal by the holder extends the lease
  ev = a.request(1, 2, 1'000'000'000, true, 5, 900'000'000);
  CHECK(ev.back().kind == LockEvent::Kind::kGranted);
  CHECK(a.validate(1, 5, 1'500'000'000));
  // a renewal with a wrong token is denied
  CHECK(a.request(2, 2, 1, true, 5, 1'000'000'000).back().kind == LockEvent::Kind::kDenied);
  // expiry: the next in line gets token 6
  ev = a.tick(1'900'000'001);
  REQUIRE(ev.size() >= 2);
  CHECK(ev[0].kind == LockEvent::Kind::kExpired);
  CHECK(ev[1].kind == LockEvent::Kind::kGranted);
  CHECK(ev[1].requester == 2);
  CHECK(ev[1].token == 6);
  CHECK_FALSE(a.validate(1, 5, 1'900'000'002));
  // release hands over to 3 with token 7; a stale release does nothing
  a.release(1, 5, 2'000'000'000);
  CHECK(a.current()->holder == 2);
  ev = a.release(2, 6, 2'000'000'000);
  CHECK(a.current()->holder == 3);
  CHECK(a.current()->token == 7);
  CHECK(a.nextToken() == 8);
}

TEST_CASE("shared map: applying per-vehicle deltas gives the merge of the vehicles' maps, once each",
          "[unit][shared_map]") {
  KdTreeOptions o;
  o.initial_box = {Vec3(0, 0, 0), Vec3(16, 16, 4)};
  o.min_cell_size_m = 1;
  SharedMap shared(o, o);
  KdTreeOptions vo = o;
  vo.add_mode = AddMode::kSet;
  vo.merge_tolerance = 500;  // vehicles may conglomerate lossily: the mirror copies their leaves
  vo.merge_across_sign = false;
  std::vector<KdTree> vehicles(3, KdTree(vo));
  std::vector<uint32_t> acked(3, 0);
  std::mt19937 rng(4);
  for (int round = 0; round < 40; ++round) {
    for (uint32_t v = 0; v < 3; ++v) {
      for (int k = 0; k < 10; ++k) {
        const double x = rng() % 16, y = rng() % 16, z = rng() % 4;
        vehicles[v].addBox({Vec3(x, y, z), Vec3(x + 1, y + 1, z + 1)}, int(rng() % 4000) - 2000);
      }
      vehicles[v].conglomerate();
      std::vector<DeltaLeaf> leaves;
      vehicles[v].changedSince(acked[v], [&](const Leaf& l) { leaves.push_back({l.box, l.value}); });
      const uint64_t version = (1ULL << 32) | vehicles[v].version();
      const uint64_t base = acked[v] ? ((1ULL << 32) | acked[v]) : 0;
      REQUIRE(shared.apply(v + 1, base, version, leaves) == DeltaResult::kApplied);
      // a redelivered delta is a duplicate and changes nothing
      CHECK(shared.apply(v + 1, base, version, leaves) == DeltaResult::kDuplicate);
      acked[v] = vehicles[v].version();
    }
  }
  std::vector<const KdTree*> ptrs{&vehicles[0], &vehicles[1], &vehicles[2]};
  CHECK(shared.shared().sameFunction(mergeOf(ptrs, o)));
  // a gap (base newer than what the merger holds) is refused
  CHECK(shared.apply(1, (1ULL << 32) | 999999, (1ULL << 32) | 1000000, {}) == DeltaResult::kGap);
}

TEST_CASE(
    "shared map, forget_contradicted: a confident newer contrary value takes the other vehicles' evidence out, "
    "their later changes count, a restart keeps it",
    "[unit][shared_map]") {
  KdTreeOptions o;
  o.initial_box = {Vec3(0, 0, 0), Vec3(16, 16, 4)};
  o.min_cell_size_m = 1;
  const Box place{Vec3(4, 4, 0), Vec3(6, 6, 2)}, wall{Vec3(10, 10, 0), Vec3(12, 12, 2)},
      other{Vec3(0, 0, 0), Vec3(2, 2, 2)};
  auto at = [](const SharedMap& m, const Box& b) { return m.shared().leafAt(b.center())->value; };
  for (MergeRule rule : {MergeRule::kSum, MergeRule::kForgetContradicted}) {
    SharedMap m(o, o);
    m.setRule(rule, 810);
    // vehicle 1 saw an obstacle at `place` and a wall; vehicle 2 agrees on the wall
    REQUIRE(m.apply(1, 0, 1, std::vector<DeltaLeaf>{{place, 2000}, {wall, 3476}}) == DeltaResult::kApplied);
    REQUIRE(m.apply(2, 0, 1, std::vector<DeltaLeaf>{{wall, 847}}) == DeltaResult::kApplied);
    CHECK(at(m, wall) == 3476 + 847);  // agreement adds under both rules
    // vehicle 2: a weak free value somewhere vehicle 1 has nothing, then sees through `place` with confidence
    REQUIRE(m.apply(2, 1, 2, std::vector<DeltaLeaf>{{other, -405}, {place, -1992}}) == DeltaResult::kApplied);
    if (rule == MergeRule::kSum) {
      CHECK(at(m, place) == 2000 - 1992);  // the plain sum: still "occupied"
      CHECK(m.baselines().empty());
      continue;
    }
    CHECK(at(m, place) == -1992);  // vehicle 1's contrary evidence left the sum
    CHECK(at(m, wall) == 3476 + 847);
    CHECK(m.forgottenVolume() == Approx(8.0));
    CHECK(m.shared().sameFunction(m.expected()));
    // vehicle 1 observes `place` again (a new hit, +847): its change from where it was forgotten counts; its
    // value was confident already, so it forgets nothing of vehicle 2's
    REQUIRE(m.apply(1, 1, 2, std::vector<DeltaLeaf>{{place, 2847}}) == DeltaResult::kApplied);
    CHECK(at(m, place) == -1992 + 847);
    // a weak contrary change (|value| < 810) forgets nothing
    REQUIRE(m.apply(1, 2, 3, std::vector<DeltaLeaf>{{other, 500}}) == DeltaResult::kApplied);
    CHECK(at(m, other) == -405 + 500);
    CHECK(m.shared().sameFunction(m.expected()));
    // the state file keeps the baselines: a restarted merger goes on the same
    auto d = decodeShared(encodeShared(m, 7), o);
    d.map.setRule(MergeRule::kForgetContradicted, 810);
    CHECK(d.map.baselines().size() == 1);
    for (SharedMap* x : {&m, &d.map})
      REQUIRE(x->apply(1, 3, 4, std::vector<DeltaLeaf>{{place, 3476}}) == DeltaResult::kApplied);
    CHECK(d.map.shared().sameFunction(m.shared()));
    CHECK(at(d.map, place) == -1992 + (3476 - 2000));  // vehicle 1 counted from its baseline
    // a confident value moving within its sign (a miss on vehicle 1's wall) forgets nothing of the others'
    REQUIRE(m.apply(1, 4, 5, std::vector<DeltaLeaf>{{wall, 3071}}) == DeltaResult::kApplied);
    CHECK(at(m, wall) == 3071 + 847);
    // vehicle 2 loses confidence and regains it on the other side: now it forgets vehicle 1's wall
    REQUIRE(m.apply(2, 2, 3, std::vector<DeltaLeaf>{{wall, -1200}}) == DeltaResult::kApplied);
    CHECK(at(m, wall) == -1200);
    // back to the plain sum: the forgotten evidence returns
    m.setRule(MergeRule::kSum, 810);
    CHECK(m.baselines().empty());
    CHECK(at(m, wall) == 3071 - 1200);
    CHECK(at(m, place) == 3476 - 1992);
    CHECK(m.shared().sameFunction(m.expected()));
    CHECK(d.map.shared().sameFunction(d.map.expected()));
  }
}

TEST_CASE("arbiter: the queue is bounded, requesters beyond max_queue are denied, a place frees when one leaves",
          "[unit][arbiter][security]") {
  LockArbiter a(1, 3'000'000'000, 2);
  REQUIRE(a.request(1, 1, 1'000'000'000, false, 0, 0).back().kind == LockEvent::Kind::kGranted);
  CHECK(a.request(2, 1, 1'000'000'000, false, 0, 1).back().kind == LockEvent::Kind::kQueued);
  CHECK(a.request(3, 1, 1'000'000'000, false, 0, 2).back().kind == LockEvent::Kind::kQueued);
  CHECK(a.request(4, 1, 1'000'000'000, false, 0, 3).back().kind == LockEvent::Kind::kDenied);
  CHECK(a.queueLength() == 2);
  // a requester already waiting may ask again (a retry), it keeps its place
  CHECK(a.request(2, 2, 1'000'000'000, false, 0, 4).back().kind == LockEvent::Kind::kQueued);
  a.release(3, 0, 5);  // 3 gives up its wait
  CHECK(a.request(4, 2, 1'000'000'000, false, 0, 6).back().kind == LockEvent::Kind::kQueued);
}

TEST_CASE("arbiter: a lease asked for INT64_MAX is held at most max_lease", "[unit][arbiter][security]") {
  LockArbiter a(1, 3'000'000'000);
  const auto ev = a.request(7, 1, INT64_MAX, false, 0, 100);
  REQUIRE(ev.back().kind == LockEvent::Kind::kGranted);
  CHECK(ev.back().expiry_ns == 100 + 3'000'000'000);
  CHECK(a.tick(100 + 3'000'000'000).front().kind == LockEvent::Kind::kExpired);
}

TEST_CASE("shared map: values near the int32 limits saturate instead of wrapping the sum", "[unit][shared][security]") {
  KdTreeOptions o;
  o.initial_box = Box{Vec3(0, 0, 0), Vec3(8, 8, 8)};
  o.min_cell_size_m = 1;
  o.add_mode = AddMode::kAdd;
  SharedMap sm(o, o);
  const Box b{Vec3(0, 0, 0), Vec3(1, 1, 1)};
  std::vector<DeltaLeaf> l1{{b, INT32_MAX}}, l2{{b, INT32_MAX - 5}}, l3{{b, INT32_MIN}};
  REQUIRE(sm.apply(1, 0, 1, l1) == DeltaResult::kApplied);
  REQUIRE(sm.apply(2, 0, 1, l2) == DeltaResult::kApplied);
  CHECK(sm.shared().leafAt(Vec3(0.5, 0.5, 0.5))->value == INT32_MAX);  // not negative
  // from INT32_MAX to INT32_MIN: a change of -2^32 + 1, held at the limit, not wrapped to +1
  REQUIRE(sm.apply(1, 1, 2, l3) == DeltaResult::kApplied);
  CHECK(sm.shared().leafAt(Vec3(0.5, 0.5, 0.5))->value < 0);
}

TEST_CASE("shared map: a leaf straddling a mirror's root is counted whole, so shared = the sum of the mirrors",
          "[unit][shared][security]") {
  KdTreeOptions o;
  o.initial_box = Box{Vec3(0, 0, 0), Vec3(8, 8, 8)};
  o.min_cell_size_m = 1;
  SharedMap sm(o, o);
  std::vector<DeltaLeaf> a{{Box{Vec3(0, 0, 0), Vec3(1, 1, 1)}, 100}};
  REQUIRE(sm.apply(1, 0, 1, a) == DeltaResult::kApplied);
  // half inside the mirror's root (x 7..8), half outside (x 8..9)
  std::vector<DeltaLeaf> b{{Box{Vec3(7, 0, 0), Vec3(9, 1, 1)}, 50}};
  REQUIRE(sm.apply(1, 1, 2, b) == DeltaResult::kApplied);
  REQUIRE(sm.shared().leafAt(Vec3(8.5, 0.5, 0.5)));
  CHECK(sm.shared().leafAt(Vec3(8.5, 0.5, 0.5))->value == 50);  // was dropped: 0
  CHECK(sm.shared().leafAt(Vec3(7.5, 0.5, 0.5))->value == 50);
  CHECK(sm.shared().sameFunction(sm.expected()));
}

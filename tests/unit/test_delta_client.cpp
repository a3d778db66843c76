// The vehicle -> shared map protocol without DDS: core::DeltaClient (the
// global mapper's half) against core::LockArbiter + core::SharedMap through
// core::applyDelta (the merger's half), with message loss, delay, expiry,
// a site restored from an older state, and a vehicle restarted with a new
// incarnation. At the end of every case the shared map equals the merge of the
// vehicle maps.
#include "helimap/core/delta_client.hpp"

#include <catch2/catch.hpp>

#include <climits>
#include <limits>
#include <random>

using namespace helimap::core;

namespace {

constexpr int64_t kMs = 1'000'000;

KdTreeOptions treeOptions() {
  KdTreeOptions o;
  o.initial_box = {Vec3(-32, -32, -8), Vec3(32, 32, 8)};
  o.min_cell_size_m = 0.5;
  return o;
}

// One vehicle's global map growing by random boxes.
struct Vehicle {
  uint32_t id;
  KdTree tree{treeOptions()};
  DeltaClient client;
  uint32_t incarnation;
  std::mt19937 rng;
  Vehicle(uint32_t i, uint32_t inc, const DeltaClientOptions& o)
      : id(i), client(o, inc), incarnation(inc), rng(i * 7 + inc) {}
  void grow(int n) {
    std::uniform_real_distribution<double> u(-30, 28);
    std::uniform_int_distribution<int> v(-50, 80);
    for (int k = 0; k < n; ++k) {
      const Vec3 lo(std::floor(u(rng)), std::floor(u(rng)), -2);
      tree.addBox({lo, lo + Vec3(1, 1, 1)}, v(rng));
    }
  }
  MapVersion version() const { return {incarnation, tree.version()}; }
};

// The site, and the channel between: what the client asks is carried out
// unless the test says the message is lost.
struct Site {
  LockArbiter arbiter{1, 10'000 * kMs};
  SharedMap shared{treeOptions(), treeOptions()};
  uint64_t applied = 0, duplicates = 0, gaps = 0, stale = 0;
};

struct Channel {
  bool lose_delta = false, lose_ack = false, lose_grant = false;
  int64_t delta_delay_ns = 0;
};

// One round: tick -> (request -> grant) -> (delta -> ack) -> release.
void round(Vehicle& v, Site& s, int64_t& now, const Channel& ch = {}) {
  auto a = v.client.tick(now, v.version());
  for (const auto& e : s.arbiter.tick(now)) (void)e;
  if (!a.request) return;
  auto ev = s.arbiter.request(v.id, a.request->request_id, a.request->lease_ns, false, 0, now);
  const LockEvent* granted = nullptr;
  for (const auto& e : ev)
    if (e.kind == LockEvent::Kind::kGranted && e.requester == v.id) granted = &e;
  if (!granted || ch.lose_grant) return;
  auto sent = v.client.onGrant({GrantStatus::kGranted, granted->request_id, granted->token}, now, v.version());
  REQUIRE(sent.delta);
  if (ch.lose_delta) return;
  now += ch.delta_delay_ns;
  std::vector<DeltaLeaf> leaves;
  v.tree.changedSince(sent.delta->since_tree, [&](const Leaf& l) { leaves.push_back({l.box, l.value}); });
  const auto ack = applyDelta(
      s.arbiter, s.shared,
      {v.id, sent.delta->seq, sent.delta->token, sent.delta->base_version, sent.delta->version, leaves}, now);
  switch (ack.result) {
    case AckResult::kApplied:
      ++s.applied;
      break;
    case AckResult::kDuplicate:
      ++s.duplicates;
      break;
    case AckResult::kGap:
      ++s.gaps;
      break;
    case AckResult::kStaleToken:
      ++s.stale;
      break;
    default:
      break;
  }
  if (ch.lose_ack) return;
  auto rel = v.client.onAck({sent.delta->seq, ack.result, ack.applied_version}, now);
  REQUIRE(rel.release);
  s.arbiter.release(v.id, rel.release->token, now);
}

void settle(std::vector<Vehicle*> vs, Site& s, int64_t& now) {
  for (int i = 0; i < 20; ++i) {
    for (auto* v : vs) round(*v, s, now);
    now += 100 * kMs;
  }
}

void requireSharedEqualsMerge(const std::vector<Vehicle*>& vs, const Site& s) {
  std::vector<const KdTree*> ts;
  for (auto* v : vs) ts.push_back(&v->tree);
  REQUIRE(s.shared.shared().sameFunction(mergeOf(ts, s.shared.shared().options())));
  for (auto* v : vs) CHECK_FALSE(v->client.hasChanges(v->version()));
}

DeltaClientOptions clientOptions() {
  DeltaClientOptions o;
  o.lease_ns = 1'000 * kMs;
  o.lock_timeout_ns = 2'000 * kMs;
  return o;
}

}  // namespace

TEST_CASE("delta client: request, grant, delta, ack, release, then incremental deltas after the first full one",
          "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions()), b(2, 1, clientOptions());
  int64_t now = 0;
  for (int step = 0; step < 10; ++step) {
    a.grow(30);
    b.grow(20);
    round(a, s, now);
    round(b, s, now);
    now += 1000 * kMs;
  }
  CHECK(s.applied == 20);
  CHECK(s.duplicates + s.gaps + s.stale == 0);
  requireSharedEqualsMerge({&a, &b}, s);
  // nothing new: no request at all
  const auto t = a.client.tick(now, a.version());
  CHECK_FALSE(t.request);
  CHECK(a.client.state() == DeltaClient::State::kIdle);
}

TEST_CASE("delta client: a lease that expires before the delta arrives -> stale token, retried, applied once",
          "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions());
  int64_t now = 0;
  a.grow(40);
  Channel late;
  late.delta_delay_ns = 1'500 * kMs;  // past the 1 s lease
  round(a, s, now, late);
  CHECK(s.stale == 1);
  CHECK(s.applied == 0);
  CHECK(s.shared.shared().leafCount() <= 1);  // nothing of it reached the shared map
  // the expiry is told to the client too (a grant EXPIRED with its token): it stays idle
  const auto e = a.client.onGrant({GrantStatus::kExpired, 0, a.client.token()}, now, a.version());
  CHECK(e.events.empty());  // already idle after the stale ack
  settle({&a}, s, now);
  CHECK(s.applied == 1);
  requireSharedEqualsMerge({&a}, s);
}

TEST_CASE("delta client: an expiry while waiting for the ack, told by the arbiter's grant topic", "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions());
  int64_t now = 0;
  a.grow(10);
  Channel lost;
  lost.lose_delta = true;
  round(a, s, now, lost);
  REQUIRE(a.client.state() == DeltaClient::State::kAwaitAck);
  now += 1'100 * kMs;
  const auto ev = s.arbiter.tick(now);
  REQUIRE(!ev.empty());
  CHECK(ev[0].kind == LockEvent::Kind::kExpired);
  const auto r = a.client.onGrant({GrantStatus::kExpired, ev[0].request_id, ev[0].token}, now, a.version());
  REQUIRE(r.events.size() == 1);
  CHECK(r.events[0] == ClientActions::Event::kLeaseExpired);
  CHECK(a.client.state() == DeltaClient::State::kIdle);
  settle({&a}, s, now);
  CHECK(s.applied == 1);
  requireSharedEqualsMerge({&a}, s);
}

TEST_CASE("delta client: a lost ack -> timeout, the same version again -> duplicate, never applied twice",
          "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions());
  int64_t now = 0;
  a.grow(25);
  Channel lost;
  lost.lose_ack = true;
  round(a, s, now, lost);
  CHECK(s.applied == 1);
  REQUIRE(a.client.state() == DeltaClient::State::kAwaitAck);
  now += 2'100 * kMs;  // past lock_timeout
  const auto t = a.client.tick(now, a.version());
  REQUIRE(t.events.size() == 1);
  CHECK(t.events[0] == ClientActions::Event::kAckTimeout);
  CHECK(t.release);  // gives the lease back
  s.arbiter.release(1, t.release->token, now);
  round(a, s, now);  // same tree version: the site has it
  CHECK(s.duplicates == 1);
  CHECK(s.applied == 1);
  CHECK_FALSE(a.client.hasChanges(a.version()));
  requireSharedEqualsMerge({&a}, s);
}

TEST_CASE("delta client: a site restored from an older state answers gap and the client resends from what it holds",
          "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions());
  int64_t now = 0;
  a.grow(20);
  round(a, s, now);
  now += 1000 * kMs;
  const SharedMap older = s.shared;  // the site's last save
  for (int i = 0; i < 3; ++i) {
    a.grow(15);
    round(a, s, now);
    now += 1000 * kMs;
  }
  CHECK(s.applied == 4);
  s.shared = older;  // the merger restarted from the older save
  a.grow(5);
  round(a, s, now);
  CHECK(s.gaps == 1);
  settle({&a}, s, now);
  CHECK(s.applied == 5);
  requireSharedEqualsMerge({&a}, s);
}

TEST_CASE("delta client: a restarted vehicle (new incarnation) resyncs fully and replaces its old contribution",
          "[unit][delta]") {
  Site s;
  auto first = std::make_unique<Vehicle>(1, 1, clientOptions());
  Vehicle b(2, 1, clientOptions());
  int64_t now = 0;
  first->grow(30);
  b.grow(30);
  settle({first.get(), &b}, s, now);
  // restart: the saved tree is reloaded, the incarnation bumped, the client new
  Vehicle again(1, 2, clientOptions());
  again.tree = first->tree;
  first.reset();
  again.grow(10);
  const auto t = again.client.tick(now, again.version());
  REQUIRE(t.request);
  s.arbiter.release(0, 0, now);
  auto ev = s.arbiter.request(1, t.request->request_id, t.request->lease_ns, false, 0, now);
  REQUIRE(ev.back().kind == LockEvent::Kind::kGranted);
  const auto d =
      again.client.onGrant({GrantStatus::kGranted, ev.back().request_id, ev.back().token}, now, again.version());
  REQUIRE(d.delta);
  CHECK(d.delta->base_version == 0);  // full
  CHECK(d.delta->since_tree == 0);
  CHECK(MapVersion::unpack(d.delta->version).incarnation == 2);
  std::vector<DeltaLeaf> leaves;
  again.tree.changedSince(0, [&](const Leaf& l) { leaves.push_back({l.box, l.value}); });
  const auto ack = applyDelta(s.arbiter, s.shared, {1, d.delta->seq, d.delta->token, 0, d.delta->version, leaves}, now);
  CHECK(ack.result == AckResult::kApplied);
  again.client.onAck({d.delta->seq, ack.result, ack.applied_version}, now);
  s.arbiter.release(1, ev.back().token, now);
  settle({&again, &b}, s, now);
  requireSharedEqualsMerge({&again, &b}, s);
}

TEST_CASE("delta client: random loss of grants, deltas and acks on three vehicles converges, nothing applied twice",
          "[unit][delta]") {
  Site s;
  Vehicle a(1, 1, clientOptions()), b(2, 1, clientOptions()), c(3, 1, clientOptions());
  std::mt19937 rng(42);
  std::bernoulli_distribution lose(0.2);
  int64_t now = 0;
  for (int step = 0; step < 200; ++step) {
    for (Vehicle* v : {&a, &b, &c}) {
      if (step < 150 && step % 5 == 0) v->grow(8);
      Channel ch;
      ch.lose_grant = lose(rng);
      ch.lose_delta = lose(rng);
      ch.lose_ack = lose(rng);
      round(*v, s, now, ch);
    }
    now += 700 * kMs;
  }
  settle({&a, &b, &c}, s, now);
  INFO("applied " << s.applied << " duplicates " << s.duplicates << " gaps " << s.gaps << " stale " << s.stale);
  CHECK(s.applied > 20);
  requireSharedEqualsMerge({&a, &b, &c}, s);
}

TEST_CASE("map version: packs (incarnation, tree) and 0 means none", "[unit][delta]") {
  const MapVersion v{3, 17};
  CHECK(v.packed() == ((3ULL << 32) | 17));
  CHECK(MapVersion::unpack(v.packed()) == v);
  CHECK(MapVersion{}.none());
  CHECK_FALSE(v.none());
}

TEST_CASE("delta limits: each finding of a hostile peer is refused with its reason", "[unit][delta][security]") {
  DeltaLimits lim;
  CHECK(lim.max_leaf_value == (1 << 24));  // 128 vehicles' sum stays exact in int32
  lim.max_leaf_value = 1000000;            // a deployment that bounds them
  lim.max_leaf_edge_m = 8192;              // and the size of a leaf
  const Box ok{Vec3(0, 0, -5), Vec3(0.5, 0.5, -4.5)};
  auto check = [&](std::vector<DeltaLeaf> leaves, uint64_t base = 0, uint64_t version = (1ull << 32) | 2,
                   uint64_t known = 0) {
    const DeltaIn d{1, 1, 1, base, version, leaves};
    const std::string why = checkDelta(d, lim, known);
    return why.substr(0, why.find(':'));
  };
  CHECK(check({{ok, 1000}}).empty());
  // one box of +-9.9e6 m with value +3000 (the whole site occupied)
  CHECK(check({{Box{Vec3(-9.9e6, -9.9e6, -9.9e6), Vec3(9.9e6, 9.9e6, 9.9e6)}, 3000}}) == "leaf_outside_site");
  CHECK(check({{Box{Vec3(0, 0, 0), Vec3(9000, 1, 1)}, 10}}) == "leaf_too_large");
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  CHECK(check({{Box{Vec3(nan, 0, 0), Vec3(1, 1, 1)}, 10}}) == "leaf_not_finite");
  CHECK(check({{Box{Vec3(0, 0, 0), Vec3(inf, 1, 1)}, 10}}) == "leaf_not_finite");
  CHECK(check({{Box{Vec3(1, 0, 0), Vec3(0, 1, 1)}, 10}}) == "leaf_inverted");
  CHECK(check({{ok, INT32_MAX}}) == "leaf_value_out_of_range");
  CHECK(check({{ok, INT32_MIN}}) == "leaf_value_out_of_range");
  // a version near UINT64_MAX after a real one: refused, so later real deltas are not duplicates
  CHECK(check({{ok, 1}}, 0, UINT64_MAX - 1, (3ull << 32) | 7) == "version_jump");
  CHECK(check({{ok, 1}}, 0, (4ull << 32) | 1, (3ull << 32) | 7).empty());    // a restart: incarnation + 1
  CHECK(check({{ok, 1}}, 0, (903ull << 32) | 1, (3ull << 32) | 7).empty());  // 900 sorties the site never saw
  CHECK(check({{ok, 1}}, 9, 8) == "version_backwards");
  std::vector<DeltaLeaf> many(lim.max_leaves + 1, {ok, 1});
  CHECK(check(many) == "too_many_leaves");
}

TEST_CASE("delta cost: a leaf off the map's lattice is refused before it is cut into millions of cells",
          "[unit][delta][security]") {
  KdTreeOptions o;
  o.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
  o.min_cell_size_m = 0.5;
  // the leaves of a tree on the same lattice cost tens of nodes, also where it grew
  KdTree t(o);
  t.addBox(Box{Vec3(-3, 5, -2), Vec3(40, 41, 0)}, 100);
  t.addBox(Box{Vec3(-700, 5, -2), Vec3(-600, 41, 0)}, 100);
  t.conglomerate();
  size_t max_cost = 0;
  std::vector<DeltaLeaf> leaves;
  t.forEachLeaf([&](const Leaf& l) {
    max_cost = std::max(max_cost, KdTree::addCost(l.box, o, 1 << 20));
    leaves.push_back({l.box, l.value});
  });
  CHECK(max_cost < 200);
  DeltaLimits lim;
  double charge = 0;
  CHECK(checkDeltaCost(leaves, o, lim, &charge).empty());
  CHECK(charge == Approx(double(leaves.size())));
  // the same leaves really cost that little in a fresh tree
  KdTree fresh(o);
  for (const auto& l : leaves) fresh.addBox(l.box, l.value);
  CHECK(fresh.sameFunction(t));
  CHECK(fresh.leafCount() <= t.leafCount() * 2);
  // one 800 m box whose faces are off the lattice: ~12 million nodes if applied
  const Box wide{Vec3(0.3, 0.3, -10.3), Vec3(800.3, 800.3, -0.3)};
  CHECK(KdTree::addCost(wide, o, 1 << 24) > 10'000'000);
  const std::vector<DeltaLeaf> hostile{{wide, 500}};
  CHECK_THAT(checkDeltaCost(hostile, o, lim), Catch::StartsWith("leaf_too_costly: leaf 0"));
  // a small off-lattice box: refused where the lattice is required (the sum would not be exact),
  // else weighted by its cost
  const std::vector<DeltaLeaf> small{{Box{Vec3(0.3, 0.3, -1.3), Vec3(10.3, 10.3, -0.3)}, 500}};
  CHECK_FALSE(lim.require_lattice);
  lim.require_lattice = true;
  CHECK_THAT(checkDeltaCost(small, o, lim), Catch::StartsWith("leaf_off_lattice: leaf 0"));
  lim.require_lattice = false;
  CHECK(checkDeltaCost(small, o, lim, &charge).empty());
  CHECK(charge > 10);
  // many costly leaves in one delta: the sum is bounded too
  DeltaLimits tight;
  tight.max_delta_cost = 20000;
  const std::vector<DeltaLeaf> many(10, small[0]);
  CHECK_THAT(checkDeltaCost(many, o, tight), Catch::StartsWith("delta_too_costly"));
  // smaller than a cell: not a node either
  lim.require_lattice = true;
  const std::vector<DeltaLeaf> tiny{{Box{Vec3(0, 0, 0), Vec3(1e-300, 1e-300, 1e-300)}, 5}};
  CHECK_THAT(checkDeltaCost(tiny, o, lim), Catch::StartsWith("leaf_off_lattice"));
}

TEST_CASE("delta cost: the leaves of trees that grew and conglomerated their grown roots are cells of the lattice",
          "[unit][delta][security]") {
  // a grown root that conglomerated into one leaf is split again by the policy: the dry run must
  // follow either history (a rectangular box and flat_z make the two axes differ early)
  std::mt19937 rng(11);
  for (int trial = 0; trial < 40; ++trial) {
    KdTreeOptions o;
    o.initial_box =
        trial % 2 ? Box{Vec3(-200, -100, -25), Vec3(200, 100, 25)} : Box{Vec3(-128, -128, -32), Vec3(128, 128, 32)};
    o.min_cell_size_m = 0.5;
    if (trial % 3 == 0) o.split_policy = SplitPolicy::kFlatZ;
    KdTree t(o);
    std::uniform_real_distribution<double> far(-3000, 3000), near(-60, 60);
    for (int k = 0; k < 6; ++k) {
      const Vec3 c = k % 2 ? Vec3(far(rng), far(rng), near(rng) / 4) : Vec3(near(rng), near(rng), near(rng) / 4);
      t.addBox(Box{c, c + Vec3(3, 2, 1)}, k % 3 == 0 ? -400 : 800);
      t.conglomerate();
      // everything known goes back to unknown now and then: grown roots become leaves
      if (k == 2) {
        t.addBox(t.rootBox(), 0);
        t.conglomerate();
      }
    }
    size_t off = 0;
    t.forEachLeaf([&](const Leaf& l) {
      bool node = false;
      (void)KdTree::addCost(l.box, o, 1 << 20, &node);
      off += !node;
    });
    INFO("trial " << trial);
    CHECK(off == 0);
  }
}

TEST_CASE("delta client: a grant of an earlier merger term than one seen is ignored (a replaced primary's)",
          "[unit][delta]") {
  DeltaClient c({}, 1);
  const MapVersion v{1, 5};
  auto r = c.tick(0, v);
  REQUIRE(r.request);
  // term 3's grant: used
  const uint64_t t3 = (uint64_t(3) << 32) | 1;
  auto g = c.onGrant({GrantStatus::kGranted, r.request->request_id, t3}, kMs, v);
  REQUIRE(g.delta);
  CHECK(g.delta->token == t3);
  c.onAck({g.delta->seq, AckResult::kApplied, v.packed()}, 2 * kMs);
  // the next request: a late grant of term 2 (a primary stopped while it granted) is not used
  const MapVersion v2{1, 6};
  r = c.tick(3 * kMs, v2);
  REQUIRE(r.request);
  const uint64_t t2 = (uint64_t(2) << 32) | 9;
  g = c.onGrant({GrantStatus::kGranted, r.request->request_id, t2}, 4 * kMs, v2);
  CHECK_FALSE(g.delta);
  REQUIRE(g.events.size() == 1);
  CHECK(g.events[0] == ClientActions::Event::kStaleGrant);
  CHECK(c.state() == DeltaClient::State::kRequested);
  // the same request granted by term 4: used
  const uint64_t t4 = (uint64_t(4) << 32) | 1;
  g = c.onGrant({GrantStatus::kGranted, r.request->request_id, t4}, 5 * kMs, v2);
  REQUIRE(g.delta);
  CHECK(g.delta->token == t4);
  // one merger per site (term 0) is not affected: tokens 1, 2, 3 ...
  DeltaClient single({}, 1);
  r = single.tick(0, v);
  CHECK(single.onGrant({GrantStatus::kGranted, r.request->request_id, 7}, kMs, v).delta);
}

// The site mergers' primary/standby roles (core/merger_ha.hpp): takeover
// times, the lapsed authority of a stopped primary, two primaries, terms.
#include "helimap/core/merger_ha.hpp"

#include <catch2/catch.hpp>

#include <cstdlib>
#include <random>

using namespace helimap::core;

namespace {
constexpr int64_t kMs = 1'000'000;
constexpr int64_t kLease = 2000 * kMs;

// Runs a merger's loop from `from` to `to`: ticks and (as primary) heartbeats every lease/8.
// Returns the first change of the given kind (kNone: none), with its time in *at.
HaChange runUntil(MergerHa& ha, int64_t from, int64_t to, HaChange::Kind kind, int64_t* at = nullptr) {
  for (int64_t t = from; t <= to; t += kLease / 8) {
    HaChange c = ha.tick(t);
    if (ha.role() == HaRole::kPrimary) ha.sent(t);
    if (c.kind == kind) {
      if (at) *at = t;
      return c;
    }
  }
  return {};
}
}  // namespace

TEST_CASE("merger roles: a lone preferred primary takes over after one lease, a standby after two", "[ha]") {
  MergerHa p({1, true, kLease}, 0, 0);
  int64_t at = 0;
  REQUIRE(runUntil(p, 0, 10 * kLease, HaChange::Kind::kPromoted, &at));
  CHECK(at >= kLease);
  CHECK(at < kLease + kLease / 4);
  CHECK(p.term() == 1);
  CHECK(p.authoritative(at));
  MergerHa s({2, false, kLease}, 0, 0);
  REQUIRE(runUntil(s, 0, 10 * kLease, HaChange::Kind::kPromoted, &at));
  CHECK(at >= 2 * kLease);
  CHECK(MergerHa::tokenBase(2) > MergerHa::tokenBase(1) + 0xfffffff0u);
}

TEST_CASE(
    "merger roles: a standby follows the primary, takes over one lease after its last heartbeat with a later term",
    "[ha]") {
  MergerHa p({1, true, kLease}, 4, 0);
  MergerHa s({2, false, kLease}, 0, 0);
  int64_t t = 0;
  REQUIRE(runUntil(p, 0, 3 * kLease, HaChange::Kind::kPromoted, &t));
  CHECK(p.term() == 5);  // one past the saved term
  // the standby hears the primary's heartbeats every lease/8 and stays standby
  HaChange c = s.onBeat({1, p.term(), p.role()}, t);
  CHECK(c.kind == HaChange::Kind::kStandby);
  CHECK(s.primaryId() == 1);
  int64_t last_beat = t;
  for (; t < 20 * kLease; t += kLease / 8) {
    CHECK(!s.tick(t));
    p.tick(t);
    p.sent(t);
    s.onBeat({1, p.term(), p.role()}, t);
    last_beat = t;
  }
  CHECK(s.role() == HaRole::kStandby);
  // the primary is gone: no more heartbeats
  int64_t cand = 0, prom = 0;
  for (int64_t u = t; u < t + 5 * kLease; u += 10 * kMs) {
    const HaChange x = s.tick(u);
    if (x.kind == HaChange::Kind::kCandidate) cand = u;
    if (x.kind == HaChange::Kind::kPromoted) {
      prom = u;
      break;
    }
  }
  REQUIRE(prom > 0);
  CHECK(cand - last_beat > kLease * 3 / 4);
  // never before one lease after the last heartbeat it received; within lease + stagger + a tick
  CHECK(prom - last_beat >= kLease);
  CHECK(prom - last_beat <= kLease + kLease / 4 + 20 * kMs);
  CHECK(s.term() == 6);
  CHECK(!s.authoritative(prom + 1));  // not before its first heartbeat as primary
  s.sent(prom);
  CHECK(s.authoritative(prom + 1));
}

TEST_CASE("merger roles: a primary stopped past its authority does nothing when it resumes, then follows the new one",
          "[ha]") {
  MergerHa p({1, true, kLease}, 0, 0);
  MergerHa s({2, false, kLease}, 0, 0);
  int64_t t = 0;
  REQUIRE(runUntil(p, 0, 3 * kLease, HaChange::Kind::kPromoted, &t));
  s.onBeat({1, p.term(), p.role()}, t);
  const int64_t stop = t;  // SIGSTOP: the primary's last heartbeat
  // the standby takes over
  int64_t prom = 0;
  for (int64_t u = stop; u < stop + 5 * kLease && !prom; u += 10 * kMs)
    if (s.tick(u).kind == HaChange::Kind::kPromoted) prom = u;
  REQUIRE(prom > 0);
  // every moment the standby acts, the stopped primary's authority has ended
  CHECK(!p.authoritative(prom));
  for (int64_t u = prom; u < prom + kLease; u += kMs) CHECK(!(p.authoritative(u) && s.authoritative(u)));
  // SIGCONT: whatever runs first, a request or the timer, finds no authority
  const int64_t resume = prom + 3 * kLease;
  CHECK(!p.authoritative(resume));
  const HaChange c = p.tick(resume);
  CHECK(c.kind == HaChange::Kind::kCandidate);
  p.sent(resume);  // a late heartbeat renews nothing
  CHECK(!p.authoritative(resume));
  // the new primary's heartbeat: it follows it
  CHECK(p.onBeat({2, s.term(), HaRole::kPrimary}, resume + kMs).kind == HaChange::Kind::kStandby);
  CHECK(p.role() == HaRole::kStandby);
  CHECK(p.term() == s.term());
  CHECK(p.primaryId() == 2);
}

TEST_CASE("merger roles: a new primary whose first heartbeat comes late (stalled after deciding) gets no authority",
          "[ha]") {
  MergerHa p({1, true, kLease}, 0, 0);
  int64_t t = 0;
  for (; p.role() != HaRole::kPrimary; t += kLease / 64) p.tick(t);
  const int64_t decided = t - kLease / 64;
  // stalled for a lease in the term's fsync: its first heartbeat renews nothing
  p.sent(decided + kLease);
  CHECK_FALSE(p.authoritative(decided + kLease));
  CHECK(p.tick(decided + kLease).kind == HaChange::Kind::kCandidate);
  // in time it does
  MergerHa q({1, true, kLease}, 0, 0);
  for (t = 0; q.role() != HaRole::kPrimary; t += kLease / 64) q.tick(t);
  q.sent(t - kLease / 64 + kLease / 16);
  CHECK(q.authoritative(t));
}

TEST_CASE("merger roles: two primaries that meet, the later term wins, of equal terms the lower id", "[ha]") {
  MergerHa a({1, true, kLease}, 0, 0), b({2, true, kLease}, 0, 0);
  int64_t t = 0;
  REQUIRE(runUntil(a, 0, 3 * kLease, HaChange::Kind::kPromoted, &t));
  REQUIRE(runUntil(b, 0, 3 * kLease, HaChange::Kind::kPromoted));
  CHECK(a.term() == b.term());
  // equal terms: 2 yields to 1, 1 ignores 2
  CHECK(!a.onBeat({2, b.term(), HaRole::kPrimary}, t));
  CHECK(b.onBeat({1, a.term(), HaRole::kPrimary}, t).kind == HaChange::Kind::kYielded);
  CHECK(b.role() == HaRole::kStandby);
  // a later term wins whatever the id
  MergerHa c({3, true, kLease}, 7, 0);
  REQUIRE(runUntil(c, 0, 3 * kLease, HaChange::Kind::kPromoted));
  CHECK(a.onBeat({3, c.term(), HaRole::kPrimary}, t).kind == HaChange::Kind::kYielded);
  // a standby ignores a primary of an earlier term than the one it follows
  CHECK(!a.onBeat({1, 1, HaRole::kPrimary}, t));
  CHECK(a.primaryId() == 3);
  // the next takeover's term is past every term seen, also a standby's
  MergerHa d({4, false, kLease}, 0, 0);
  d.onBeat({5, 40, HaRole::kStandby}, 0);
  REQUIRE(runUntil(d, 0, 5 * kLease, HaChange::Kind::kPromoted));
  CHECK(d.term() == 41);
}

TEST_CASE("merger roles: a restarted primary does not hold back the standby that is taking over", "[ha]") {
  // the standby (2) lost its primary (1) and is a candidate; 1 restarts and is in its start-up wait
  MergerHa s({2, false, kLease}, 0, 0);
  int64_t t = 0;
  s.onBeat({1, 3, HaRole::kPrimary}, t);
  REQUIRE(s.role() == HaRole::kStandby);
  int64_t cand = 0;
  for (; !cand; t += kLease / 64)
    if (s.tick(t).kind == HaChange::Kind::kCandidate) cand = t;
  MergerHa a({1, true, kLease}, 3, cand);
  int64_t prom = 0;
  for (t = cand; t < cand + 4 * kLease && !prom; t += kLease / 64) {
    s.onBeat({1, a.term(), a.role(), a.starting()}, t);
    a.onBeat({2, s.term(), s.role(), s.starting()}, t);
    if (a.tick(t).kind == HaChange::Kind::kPromoted) FAIL("the restarted merger took over first");
    if (s.tick(t).kind == HaChange::Kind::kPromoted) {
      prom = t;
      s.sent(t);
    }
  }
  REQUIRE(prom > 0);
  CHECK(prom - cand <= kLease / 4 + kLease / 16);
  CHECK(s.term() == 4);
  CHECK(a.onBeat({2, s.term(), HaRole::kPrimary}, prom).kind == HaChange::Kind::kStandby);
}

TEST_CASE("merger roles: random heartbeat delays and stalls never leave two mergers authoritative at once", "[ha]") {
  // two mergers exchange heartbeats through a link with random delay; either may stall (SIGSTOP)
  // for a random time; at every millisecond at most one is authoritative
  std::mt19937 rng(7);
  const char* env = std::getenv("HELIMAP_HA_RUNS");
  const int runs = env ? std::atoi(env) : 40;
  int total_takeovers = 0;
  for (int run = 0; run < runs; ++run) {
    // both prefer primary in every other run (a start-up race of equals)
    MergerHa m[2] = {MergerHa({1, true, kLease}, 0, 0), MergerHa({2, run % 2 == 1, kLease}, 0, 0)};
    int64_t next_beat[2] = {0, 0}, stalled_until[2] = {0, 0};
    uint32_t saved[2] = {0, 0};
    struct Flight {
      int to;
      int64_t at;
      HaBeat b;
    };
    std::vector<Flight> link;
    int takeovers = 0;
    for (int64_t t = 0; t < 120 * kLease / 10; t += kMs) {
      for (int i = 0; i < 2; ++i) {
        if (t < stalled_until[i]) continue;
        // kill -9 and a restart: a new merger with the term it saved when it last took over
        if (std::uniform_int_distribution<int>(0, 30000)(rng) == 0) m[i] = MergerHa(m[i].options(), saved[i], t);
        if (std::uniform_int_distribution<int>(0, 8000)(rng) == 0)
          stalled_until[i] = t + std::uniform_int_distribution<int64_t>(0, 3 * kLease)(rng);
        // after a stall the timer may run before the heartbeats that arrived meanwhile are read
        const bool tick_first = std::uniform_int_distribution<int>(0, 1)(rng) == 1;
        // a merger writes its heartbeat at once when it takes over (as the merger process does)
        // (sometimes it stalls between the decision and that heartbeat: in the term's fsync, say)
        auto tickAndBeat = [&] {
          if (m[i].tick(t).kind != HaChange::Kind::kPromoted) return;
          ++takeovers;
          saved[i] = m[i].highestTerm();  // the merger saves the latest term it knows whenever it grows
          next_beat[i] = t;
          if (std::uniform_int_distribution<int>(0, 3)(rng) == 0)
            stalled_until[i] = t + 1 + std::uniform_int_distribution<int64_t>(0, 3 * kLease)(rng);
        };
        if (tick_first) tickAndBeat();
        for (auto it = link.begin(); it != link.end();)
          if (it->to == i && it->at <= t) {
            m[i].onBeat(it->b, t);
            saved[i] = std::max(saved[i], m[i].highestTerm());
            it = link.erase(it);
          } else {
            ++it;
          }
        if (!tick_first) tickAndBeat();
        if (t < stalled_until[i]) continue;  // stalled right after taking over
        if (t >= next_beat[i]) {
          m[i].sent(t);
          next_beat[i] = t + m[i].heartbeatPeriodNs();
          // a primary whose authority was not renewed does not announce itself (as the process)
          if (m[i].role() == HaRole::kPrimary && !m[i].authoritative(t)) continue;
          link.push_back({1 - i,
                          t + std::uniform_int_distribution<int64_t>(0, 50 * kMs)(rng),
                          {m[i].options().merger_id, m[i].term(), m[i].role(), m[i].starting()}});
        }
      }
      // what a stalled process would see on waking is its own clock: authoritative() at t
      const bool a0 = t >= stalled_until[0] && m[0].authoritative(t);
      const bool a1 = t >= stalled_until[1] && m[1].authoritative(t);
      INFO("run " << run << " t " << t / kMs << " ms");
      REQUIRE(!(a0 && a1));
    }
    total_takeovers += takeovers;
  }
  // and a primary is elected again and again (a run can be all stalls: counted over all of them)
  CHECK(total_takeovers >= runs);
}

// Who of the site's mergers is the primary (docs/reliability.md, "No single
// point of failure"), as a pure state machine over an injected steady clock
// (ns). Each merger publishes a heartbeat every lease/16 (its id, the term it
// is in or follows, its role) and ticks every lease/64; the primary's
// heartbeat is its lease on the role. The reasoning assumes a heartbeat is
// delivered within lease/16 (loopback: about a millisecond).
//
//  * A primary acts (grants, acknowledges, publishes) only while its last
//    heartbeat is younger than lease/2 on its own clock. A primary that was
//    stopped or starved past that (SIGSTOP, a stalled host) finds its
//    authority gone when it runs again, before it does anything, and starts
//    over as a candidate: it never acts beside a primary of a later term.
//  * A standby that has received no primary heartbeat for 3/4 of the lease
//    becomes a candidate; a candidate that goes on hearing none for another
//    lease/4, ticking all the while (a gap of over lease/8 between two ticks,
//    a stall, starts the wait again: what arrived meanwhile is read first),
//    and hears no candidate that goes first (one that lost its primary goes
//    before one in its start-up wait, so a restarted merger does not hold
//    back the standby that is taking over; of two alike the lower id), takes
//    over
//    with a term one past every term it has seen. So a
//    takeover starts no earlier than one lease after the last heartbeat was
//    received, which is after the old primary's authority ended: no two
//    primaries act at once, without comparing the hosts' clocks.
//  * Two primaries that see each other (a start-up race, a healed
//    partition): the later term wins; of equal terms the lower id.
//  * At start a merger is a candidate: it becomes standby on the first
//    primary heartbeat; a merger configured as primary takes over after one
//    lease without a primary, a standby (or a primary that hears another
//    merger, e.g. restarted while its standby takes over) after two; plus a
//    stagger by id.
// Fencing tokens carry the term in their high 32 bits (tokenBase), so the
// tokens of a later primary are greater than every token of earlier ones.
// Thread safety: none; the merger calls it from its executor thread.
#pragma once

#include <cstdint>
#include <string>

namespace helimap::core {

enum class HaRole : uint8_t { kCandidate = 0, kStandby = 1, kPrimary = 2 };
const char* toString(HaRole r);

struct HaOptions {
  uint32_t merger_id = 1;      // unique among the site's mergers, > 0
  bool prefer_primary = true;  // at start: take over after one lease of silence (false: two)
  int64_t lease_ns = 2'000'000'000;
};

struct HaBeat {
  uint32_t merger_id;
  uint32_t term;  // a primary: its term; a standby: the term of the primary it follows
  HaRole role;
  bool starting = false;  // a candidate in its start-up wait
};

struct HaChange {
  // kPromoted: now primary (term); kStandby: following a primary (a new one: resynchronise);
  // kCandidate: the primary's heartbeat or our own authority lapsed; kYielded: a primary gave way to a later one
  enum class Kind : uint8_t { kNone, kPromoted, kStandby, kCandidate, kYielded } kind = Kind::kNone;
  uint32_t term = 0;
  std::string why;  // for the log
  explicit operator bool() const { return kind != Kind::kNone; }
};

class MergerHa {
 public:
  MergerHa(const HaOptions& o, uint32_t saved_term, int64_t now_ns);

  // A heartbeat of another merger (one's own is ignored), received at now.
  HaChange onBeat(const HaBeat& b, int64_t now_ns);
  // Periodically (every tickPeriodNs()): loses a lapsed authority, takes over.
  // After kPromoted the caller writes its heartbeat at once: the authority of a new primary
  // starts with its first heartbeat, and only if that comes within lease/8 of the decision.
  HaChange tick(int64_t now_ns);
  // The primary wrote its heartbeat at now: its authority runs lease/2 from here.
  // Call tick() first: a lapsed authority is not renewed by a late heartbeat.
  void sent(int64_t now_ns);
  // Whether this merger may grant, acknowledge and publish now.
  [[nodiscard]] bool authoritative(int64_t now_ns) const;

  [[nodiscard]] HaRole role() const { return role_; }
  [[nodiscard]] bool starting() const { return role_ == HaRole::kCandidate && started_; }
  [[nodiscard]] uint32_t term() const { return term_; }             // this merger's (primary) or followed term
  [[nodiscard]] uint32_t highestTerm() const { return highest_; }   // of every heartbeat seen, and our own
  [[nodiscard]] uint32_t primaryId() const { return primary_id_; }  // the primary followed (0: none known)
  // the caller writes its heartbeat this often, and ticks four times as often
  [[nodiscard]] int64_t heartbeatPeriodNs() const { return opt_.lease_ns / 16; }
  [[nodiscard]] int64_t tickPeriodNs() const { return opt_.lease_ns / 64; }
  [[nodiscard]] const HaOptions& options() const { return opt_; }

  // The first fencing token of a term: term << 32 | 1.
  static uint64_t tokenBase(uint32_t term) { return (static_cast<uint64_t>(term) << 32) | 1u; }

 private:
  HaChange promote(int64_t now, const char* why);
  HaOptions opt_;
  HaRole role_ = HaRole::kCandidate;
  uint32_t term_ = 0, highest_ = 0, primary_id_ = 0;
  int64_t candidate_since_ = 0, last_primary_ns_ = 0, authority_until_ = 0;
  bool started_ = true;       // still in the start-up candidacy (its longer wait)
  bool was_primary_ = false;  // a candidate that lost its own authority
  bool heard_peer_ = false;   // a standby's heartbeat seen
  int64_t last_tick_ = 0;
  bool first_beat_ = false;  // promoted, its first heartbeat as primary not written yet
  int64_t promoted_ns_ = 0;
};

}  // namespace helimap::core

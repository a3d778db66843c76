#include "helimap/core/merger_ha.hpp"

#include <algorithm>

namespace helimap::core {

const char* toString(HaRole r) {
  switch (r) {
    case HaRole::kCandidate:
      return "candidate";
    case HaRole::kStandby:
      return "standby";
    case HaRole::kPrimary:
      return "primary";
  }
  return "?";
}

MergerHa::MergerHa(const HaOptions& o, uint32_t saved_term, int64_t now)
    : opt_(o), term_(saved_term), highest_(saved_term), candidate_since_(now), last_tick_(now) {}

HaChange MergerHa::promote(int64_t now, const char* why) {
  term_ = highest_ = highest_ + 1;
  role_ = HaRole::kPrimary;
  primary_id_ = opt_.merger_id;
  // no authority until its first heartbeat as primary is written (sent(), at once): a peer that
  // has not heard it may still be a candidate
  authority_until_ = now;
  first_beat_ = true;
  promoted_ns_ = now;
  started_ = false;
  return {HaChange::Kind::kPromoted, term_, why};
}

HaChange MergerHa::onBeat(const HaBeat& b, int64_t now) {
  if (b.merger_id == opt_.merger_id) return {};
  highest_ = std::max(highest_, b.term);
  // a standby, or a candidate that is taking over: a merger that starts waits for it
  if (b.role == HaRole::kStandby || (b.role == HaRole::kCandidate && !b.starting)) heard_peer_ = true;
  // two candidates: one that lost its primary goes before one in its start-up wait, and of two
  // alike the lower id; the other starts its wait again
  if (b.role == HaRole::kCandidate && role_ == HaRole::kCandidate) {
    const bool first = b.starting == started_ ? b.merger_id < opt_.merger_id : !b.starting;
    if (first) candidate_since_ = now;
  }
  if (role_ == HaRole::kPrimary) {
    // two primaries: the later term wins, of equal terms the lower id; the loser yields at once
    if (b.role == HaRole::kPrimary && (b.term > term_ || (b.term == term_ && b.merger_id < opt_.merger_id))) {
      role_ = HaRole::kStandby;
      term_ = b.term;
      primary_id_ = b.merger_id;
      last_primary_ns_ = now;
      return {HaChange::Kind::kYielded, term_,
              "merger " + std::to_string(b.merger_id) + " is primary in term " + std::to_string(b.term)};
    }
    // a later term known elsewhere (this one restarted with an older term, or a partition healed):
    // its tokens would not be the greatest; it steps down and a takeover gives a later term
    if (b.role != HaRole::kPrimary && b.term > term_) {
      role_ = HaRole::kCandidate;
      candidate_since_ = now;
      was_primary_ = true;
      return {HaChange::Kind::kCandidate, term_,
              "merger " + std::to_string(b.merger_id) + " knows term " + std::to_string(b.term) + ", later than ours"};
    }
    return {};
  }
  if (b.role != HaRole::kPrimary) return {};
  // a primary of an earlier term than the one followed is a stale one: it steps down when it hears
  // of ours; meanwhile a candidate does not take over beside it
  if (b.term < term_) {
    if (role_ == HaRole::kCandidate) candidate_since_ = now;
    return {};
  }
  const bool changed = role_ != HaRole::kStandby || primary_id_ != b.merger_id || term_ != b.term;
  role_ = HaRole::kStandby;
  term_ = b.term;
  primary_id_ = b.merger_id;
  last_primary_ns_ = now;
  started_ = false;
  if (!changed) return {};
  return {HaChange::Kind::kStandby, term_,
          "following merger " + std::to_string(b.merger_id) + ", primary in term " + std::to_string(b.term)};
}

HaChange MergerHa::tick(int64_t now) {
  const int64_t L = opt_.lease_ns;
  // a gap between ticks (this process was stopped or starved): what arrived meanwhile may not have
  // been read yet, so a candidacy starts again rather than end now. L/8 is less than the wait (L/4)
  // less a heartbeat period (L/16) and a delivery: a peer that took over while this one was stopped
  // can only have done so after a silence longer than that
  const bool gap = now - last_tick_ > L / 8;
  last_tick_ = now;
  if (gap && role_ == HaRole::kCandidate) candidate_since_ = now;
  switch (role_) {
    case HaRole::kPrimary:
      if (now > authority_until_) {
        role_ = HaRole::kCandidate;
        candidate_since_ = now;
        was_primary_ = true;
        return {HaChange::Kind::kCandidate, term_,
                "authority lapsed: no heartbeat written for " +
                    std::to_string((now - (authority_until_ - L / 2)) / 1000000) + " ms (stopped or starved)"};
      }
      return {};
    case HaRole::kStandby:
      if (now - last_primary_ns_ > L * 3 / 4) {
        role_ = HaRole::kCandidate;
        candidate_since_ = now;
        was_primary_ = false;
        return {HaChange::Kind::kCandidate, term_,
                "no heartbeat of primary " + std::to_string(primary_id_) + " for " +
                    std::to_string((now - last_primary_ns_) / 1000000) + " ms"};
      }
      return {};
    case HaRole::kCandidate: {
      // a stagger by id, so that two candidates rarely take over at the same moment
      const int64_t stagger = static_cast<int64_t>(opt_.merger_id % 16) * (L / 64);
      int64_t wait = L / 4 + stagger;
      // at start: a standby heard (the old primary restarted while its standby takes over) waits two
      if (started_) wait = (opt_.prefer_primary && !heard_peer_ ? L : 2 * L) + stagger;
      if (was_primary_) wait = L + stagger;  // give a standby that took over time to be heard
      if (now - candidate_since_ >= wait)
        return promote(now, started_ ? "no primary heard since the start" : "no primary heard");
      return {};
    }
  }
  return {};
}

void MergerHa::sent(int64_t now) {
  // the first heartbeat of a new primary gives it authority only if it comes soon after the
  // decision (a merger stalled in between, e.g. in the term's fsync, may have been overtaken by a
  // peer that decided meanwhile: it goes back to candidate at the next tick instead)
  const bool first_in_time = first_beat_ && now - promoted_ns_ <= opt_.lease_ns / 8;
  if (role_ == HaRole::kPrimary && (now <= authority_until_ || first_in_time))
    authority_until_ = std::max(authority_until_, now + opt_.lease_ns / 2);
  first_beat_ = false;
}

bool MergerHa::authoritative(int64_t now) const {
  return role_ == HaRole::kPrimary && now <= authority_until_;
}

}  // namespace helimap::core

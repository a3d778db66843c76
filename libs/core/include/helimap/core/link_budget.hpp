// The vehicle -> site link under a byte budget (pure): what to send next, and
// when there is budget to send it.
//
// The thesis (§9.1.2) asks to spread the transfer over time and to send coarse
// views first. Instead of every leaf changed since the last acknowledged
// delta in one message, the vehicle keeps a set of dirty *regions* (cubes of
// region_m) and sends, while the budget allows, the current tree's leaves of
// the most urgent regions, clipped to them. Values are read at send time, so
// the order between regions never matters (Set semantics: a region sent later
// simply carries the newer values), and a region changed again after it was
// sent is dirty again. A region is clean only when the site acknowledged it;
// a lost or refused piece puts its regions back.
//
// Priority (lower first): 0 a region with an occupied leaf within
// near_vehicle_m of the vehicle; 1 any other region with an occupied leaf;
// 2 a free region, sent coarse: the whole region as one box with the
// volume-weighted mean of its leaves (the parents' mean of §9.1.2); 3 the same
// region refined to its leaves; 4 a region with unknown space only that the
// site may hold something else for (it was sent before with a known value).
// An unknown-only region never sent is clean at once: the site's copy of it
// is unknown already (what a split leaves behind marks many such regions).
// Ties: the oldest dirty first.
//
// TokenBucket: budget_bytes_per_s refills it, up to burst_s seconds of budget;
// a piece may be sent when the bucket is half full and its actual bytes (after
// compression, plus a per-piece overhead for headers and the lock round trip)
// are taken out, possibly below zero: the mean rate never exceeds the budget.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/shared_map.hpp"

#include <algorithm>
#include <cstdint>
#include <map>
#include <set>
#include <vector>

namespace helimap::core {

struct LinkBudgetOptions {
  double budget_bytes_per_s = 0;    // 0: no budget (everything changed in one delta, the earlier protocol)
  double burst_s = 1.0;             // the bucket holds at most this many seconds of budget
  double region_m = 8.0;            // edge of a dirty region (a multiple of the tree's min cell)
  double near_vehicle_m = 30.0;     // occupied changes this close to the vehicle go first
  size_t overhead_bytes = 1000;     // counted per piece: RTPS/UDP/IP headers, lock request/grant/ack/release
  double reserved_bytes_per_s = 0;  // of the budget, left to what DDS sends anyway (discovery, liveliness)
  [[nodiscard]] double deltaRate() const { return budget_bytes_per_s - reserved_bytes_per_s; }
  void validate() const;  // throws std::invalid_argument naming the field
};

class TokenBucket {
 public:
  TokenBucket(double bytes_per_s, double burst_s);
  void refill(int64_t now_ns);
  // a piece waits until the bucket holds half of its capacity (pieces big
  // enough that their fixed overhead stays small)
  [[nodiscard]] bool canSend() const { return tokens_ > 0 && tokens_ >= 0.5 * cap_; }
  [[nodiscard]] double tokens() const { return tokens_; }
  void take(double bytes) { tokens_ -= bytes; }

 private:
  double rate_, cap_, tokens_;
  int64_t last_ns_ = -1;
};

struct LinkPiece {
  std::vector<DeltaLeaf> leaves;
  size_t regions = 0;
  int best_priority = 5;  // the most urgent class in it (0..4; 5: empty)
  size_t coarse_regions = 0;
};

struct LinkStats {
  uint64_t regions_marked = 0, pieces = 0, leaves = 0, coarse_sent = 0, refined = 0, restored = 0;
  uint64_t unknown_dropped = 0;  // unknown-only regions the site never had anything else for
};

class LinkPlanner {
 public:
  explicit LinkPlanner(const LinkBudgetOptions& o);

  // The leaf `box` changed (from KdTree::changedSince).
  void mark(const Box& box, uint64_t seq);
  // Everything the tree holds is dirty (a full resync). everything: also the
  // unknown leaves, and every region counts as one the site may hold other
  // values for (after a restart or a gap the site's copy is not known).
  void markAll(const KdTree& tree, uint64_t seq, bool everything = false);
  [[nodiscard]] bool pending() const { return !dirty_.empty(); }
  [[nodiscard]] size_t dirtyRegions() const { return dirty_.size(); }
  [[nodiscard]] size_t inFlightRegions() const { return inflight_.size(); }

  // The next piece: the most urgent dirty regions' leaves (clipped) until
  // max_leaves; those regions are in flight afterwards.
  LinkPiece take(const KdTree& tree, const Vec3& vehicle, size_t max_leaves);
  // The site acknowledged the piece in flight: its regions are clean (a
  // coarse one is dirty again at the refine class).
  void commit();
  // The piece in flight was lost or refused: its regions are dirty again.
  void restore();
  [[nodiscard]] const LinkStats& stats() const { return stats_; }

  // Piece numbers (the tree half of MapDelta.version under a budget): a new
  // piece always gets a number never sent before, so a piece that was applied
  // but whose ack was lost is not answered DUPLICATE when its regions, put
  // back, travel again in a newer piece.
  [[nodiscard]] uint32_t nextPiece(uint32_t acked) const { return std::max(acked, sent_piece_) + 1; }
  void sentPiece(uint32_t piece) { sent_piece_ = std::max(sent_piece_, piece); }

 private:
  using Key = std::array<int32_t, 3>;
  struct Region {
    uint64_t since;    // mark order (oldest first)
    bool coarse_done;  // its coarse view reached the site: refine next
  };
  [[nodiscard]] Box boxOf(const Key& k) const;
  LinkBudgetOptions opt_;
  std::map<Key, Region> dirty_;
  std::map<Key, Region> inflight_;
  std::set<Key> inflight_coarse_;  // regions whose piece carried the coarse view only
  std::set<Key> known_;            // regions sent with a known (non-init) value at least once
  LinkStats stats_;
  uint32_t sent_piece_ = 0;
};

}  // namespace helimap::core

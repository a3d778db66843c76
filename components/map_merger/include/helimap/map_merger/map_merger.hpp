// map_merger (once per site): the shared global map of all vehicles and the
// locking arbiter that guards it (thesis §9.1.2).
//  * LockRequest -> LockGrant with a strictly increasing fencing token, first
//    come first served, lease expiry, renewal, LockRelease; the token sequence
//    is persisted (<state_dir>/lock_token) before a grant is sent.
//  * MapDelta is applied only under the current token and idempotently by
//    (vehicle, version); every delta is answered with a DeltaAck.
//  * Conglomeration and snapshots run in the same single thread as deltas, so
//    they are mutually exclusive with writes; readers see whole versions.
//  * Saves and reloads the shared tree and the per-vehicle mirrors atomically;
//    an applied delta is journaled (fsynced) before its ack, so a crash loses
//    nothing acknowledged (docs/reliability.md).
//  * Publishes SharedMapDelta and MapStats; appends every lock and delta event
//    to <state_dir>/lock_log.csv.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/core/delta_client.hpp"
#include "helimap/core/lock_arbiter.hpp"
#include "helimap/core/shared_map.hpp"
#include "helimap/runtime/component.hpp"

#include <cstdio>

namespace helimap::map_merger {

struct Options {
  core::KdTreeOptions tree;  // the shared tree (and the mirrors' lattice)
  std::string state_dir = "out/state";
  double save_interval_s = 5.0;
  // every this many mission seconds, a copy of the shared tree goes to
  // <state_dir>/history/shared_<mission ms>.hmap (what helimap-mapctl report
  // animates); 0: none
  double history_period_s = 0;
  uint32_t history_keep = 500;  // the newest copies kept (each is the size of the shared map then)
  double max_lease_s = 10.0;
  double conglomerate_period_s = 1.0;
  double publish_period_s = 1.0;         // MapStats, and SharedMapDelta at the latest
  double publish_min_interval_s = 0.05;  // a SharedMapDelta follows an applied delta, at most this often
  bool lock_log = true;
  // where vehicles contradict each other, the newer confident observation wins (docs/accuracy.md)
  core::MergeRule merge_rule = core::MergeRule::kForgetContradicted;
  int32_t forget_threshold = 810;  // |value| of a change that contradicts (810: two misses of the clamped rule)
  // what one delta may carry (docs/security.md); beyond it the delta is refused whole
  core::DeltaLimits limits;
  // leaves one vehicle may have applied per second, with a burst of limits.max_leaves (0: no limit);
  // a delta beyond it is refused (DELTA_INVALID) and the vehicle's next try carries it
  double max_leaves_per_s = 1e6;
  double query_cpu_share = 0.25;  // of a core, per peer, for live queries (live::QueryBudget; 0: no limit)
  uint32_t max_lock_queue = 64;   // requesters waiting for the lock at once; more are denied
  // every applied delta is appended to <state_dir>/shared.journal and fsynced before it is acknowledged;
  // replayed on top of the shared map at start, emptied at each save (false: acknowledged deltas since
  // the last save are lost by a crash)
  bool journal = true;
  // A standby merger (docs/reliability.md, "No single point of failure"): off, one merger per site
  // as before; on, every merger of the site with its own merger_id and state_dir elects a primary,
  // the others mirror it and take over when it is gone
  struct Ha {
    bool enabled = false;
    uint32_t merger_id = 1;      // unique among the site's mergers
    bool prefer_primary = true;  // at start: primary takes over after one lease of silence, standby after two
    double lease_s = 2.0;        // a standby takes over this long after the primary's last heartbeat
    // the primary acknowledges a delta once its standby has it too; a standby that has not answered in
    // this long is left behind (acknowledged alone, counted) until it catches up
    double standby_ack_timeout_s = 0.5;
  } ha;
};

void describe(config::Schema& s, Options& o);

class MapMerger : public runtime::Component {
 public:
  MapMerger(runtime::Context ctx, Options o);
  ~MapMerger() override;
  void configure(dds::Executor& exec) override;
  void deactivate() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The component's description for a process main or helimap-container: its
// own Options, their schema, and a factory.
runtime::ComponentSpec spec();

}  // namespace helimap::map_merger

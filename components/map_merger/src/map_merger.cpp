#include "helimap/map_merger/map_merger.hpp"

#include "helimap/core/link_budget.hpp"

#include "helimap/core/delta_client.hpp"
#include "helimap/core/journal.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/merger_ha.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/io/background_writer.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/journal_file.hpp"
#include "helimap/link/leaf_pack.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>

namespace helimap::map_merger {

void describe(config::Schema& s, Options& o) {
  s.section("tree", [&](config::Schema& t) { config::describe(t, o.tree); });
  s.field("state_dir", o.state_dir, "directory of durable state (shared map, token, lock log)");
  s.field("save_interval_s", o.save_interval_s, "save the shared map this often", {0.1, 1e6});
  s.field("history_period_s", o.history_period_s,
          "copy the shared tree to <state_dir>/history/shared_<mission ms>.hmap this often, in mission seconds "
          "(helimap-mapctl report animates them; 0: never)",
          {0, 1e6});
  s.field("history_keep", o.history_keep,
          "the newest history copies kept, the older removed (each about the size of the shared map then)", {1, 1e6});
  s.field("max_lease_s", o.max_lease_s, "longest lease granted", {0.01, 3600});
  s.field("conglomerate_period_s", o.conglomerate_period_s, "conglomerate the shared tree this often", {0.01, 1e6});
  s.field("publish_period_s", o.publish_period_s, "publish MapStats (and any unpublished change) this often",
          {0.01, 1e6});
  s.field("publish_min_interval_s", o.publish_min_interval_s,
          "an applied delta is published as a SharedMapDelta at once, at most this often", {0, 1e6});
  s.field("lock_log", o.lock_log, "append lock and delta events to <state_dir>/lock_log.csv");
  s.choice("merge_rule", o.merge_rule,
           "the shared value: forget_contradicted = the vehicles' sum, less the evidence a newer confident "
           "observation of another vehicle contradicts (an obstacle that left is cleared); sum = the plain sum",
           {{"forget_contradicted", core::MergeRule::kForgetContradicted}, {"sum", core::MergeRule::kSum}});
  int ft = o.forget_threshold;
  s.field("forget_threshold", ft,
          "forget_contradicted: the magnitude at which a value contradicts (two clamped misses: 810)", {1, 1e9});
  o.forget_threshold = ft;
  s.section("limits", [&](config::Schema& l) {
    l.field("site_extent_m", o.limits.site_extent_m, "every leaf of a delta lies within +-this of the origin (m)",
            {1, 1e7});
    l.field("max_leaf_edge_m", o.limits.max_leaf_edge_m, "the longest edge of a leaf (m)", {0.01, 1e7});
    int mv = o.limits.max_leaf_value;
    l.field("max_leaf_value", mv, "the largest |value| of a leaf", {1, 2147483647});
    o.limits.max_leaf_value = mv;
    uint64_t ml = o.limits.max_leaves;
    l.field("max_leaves", ml,
            "leaves in one delta (a vehicle with more changes at once sends pieces: global_mapper link budget)",
            {1, 1e9});
    o.limits.max_leaves = ml;
    l.field("max_incarnation_jump", o.limits.max_incarnation_jump,
            "how far a vehicle's incarnation (restart count) may jump between two deltas", {1, 1e9});
    uint64_t mc = o.limits.max_leaf_cost;
    l.field("max_leaf_cost", mc,
            "nodes one leaf may create in the shared tree (a leaf off the tree's lattice is cut down to the minimum "
            "cell along its faces)",
            {64, 1e9});
    o.limits.max_leaf_cost = mc;
    uint64_t dc = o.limits.max_delta_cost;
    l.field("max_delta_cost", dc, "nodes one delta's leaves may create in the shared tree, summed", {1024, 1e12});
    o.limits.max_delta_cost = dc;
    l.field("require_lattice", o.limits.require_lattice,
            "every leaf one cell of the tree's lattice (the vehicles' tree options are the merger's): only then is "
            "the shared map exactly the sum of the vehicles' maps");
  });
  s.field("max_leaves_per_s", o.max_leaves_per_s,
          "leaves one vehicle may have applied per second, burst limits.max_leaves (0: no limit)", {0, 1e9});
  s.field("query_cpu_share", o.query_cpu_share,
          "share of a core one peer (a participant) may use for its map queries, averaged over 0.5 s; more are "
          "answered MAP_ERROR_BUSY (0: no limit)",
          {0, 1});
  s.field("max_lock_queue", o.max_lock_queue, "requesters that may wait for the lock at once; more are denied",
          {1, 1e6});
  s.field("journal", o.journal,
          "journal every applied delta (fsynced) before acknowledging it; replayed at start (false: a crash loses "
          "what was acknowledged since the last save)");
  s.section("ha", [&](config::Schema& h) {
    h.field("enabled", o.ha.enabled,
            "several mergers for the site: one primary, the others standbys that mirror it and take over when "
            "it is gone (each with its own merger_id and state_dir)");
    h.field("merger_id", o.ha.merger_id, "this merger's id, unique among the site's mergers", {1, 4294967295.0});
    h.choice("role", o.ha.prefer_primary,
             "the role it prefers at start: primary takes over after one lease without a primary, standby after "
             "two",
             {{"primary", true}, {"standby", false}});
    h.field("lease_s", o.ha.lease_s,
            "a standby takes over this long after the primary's last heartbeat; the primary stops acting half "
            "of it after its last heartbeat",
            {0.2, 3600});
    h.field("standby_ack_timeout_s", o.ha.standby_ack_timeout_s,
            "the primary acknowledges a delta once a standby has it too; a standby silent this long is left "
            "behind (acknowledged without it, counted) until it has caught up",
            {0.01, 3600});
  });
}

struct MapMerger::Impl {
  runtime::Context& ctx;
  runtime::Health& health;
  Options opt;
  core::SharedMap shared;
  core::LockArbiter arbiter;
  std::string state_path, token_path, log_path;
  std::unique_ptr<io::JournalFile> journal;  // null: journal off, or failed until the next save
  FILE* log = nullptr;
  bool dirty = false;
  int64_t oldest_source_ns = -1;   // the oldest vehicle change applied since the last SharedMapDelta
  uint32_t published_version = 0;  // shared tree version of the last SharedMapDelta (0: none since start)
  uint32_t epoch = 0;              // bumped and saved at every start: versions of two starts never compare
  std::string epoch_path;
  std::unique_ptr<live::SnapshotServer> snapshots;
  std::unique_ptr<live::QueryServer> queries;
  uint64_t packedVersion() const { return (static_cast<uint64_t>(epoch) << 32) | shared.shared().version(); }
  uint64_t lock_waits = 0, rejected = 0;
  runtime::Percentiles delta_age_us;  // the oldest change a delta carries -> applied
  // per vehicle: the oldest laser sample behind an applied delta -> in the shared map
  std::map<uint32_t, runtime::Percentiles> stamp_to_shared;
  std::map<uint32_t, core::TokenBucket> leaf_budget;  // per vehicle: max_leaves_per_s
  // the percentiles sort their windows: reported once per publish_period_s, not per delta
  void reportAges() {
    runtime::reportPercentiles(health, "delta_age", delta_age_us);
    runtime::reportPercentiles(health, "journal_sync", sync_us);
    for (const auto& [v, a] : stamp_to_shared) {
      runtime::reportPercentiles(health, "stamp_to_shared", a, "_v" + std::to_string(v));
      runtime::reportHistogram(health, "stamp_to_shared", a, "_v" + std::to_string(v));
    }
  }
  bool publish_pending = false;
  int64_t last_publish_ns = INT64_MIN / 2;  // mission-speed steady clock
  std::chrono::steady_clock::time_point last_save = std::chrono::steady_clock::now();

  std::unique_ptr<dds::Subscription<helimap_msg_MapDelta>> delta_reader;
  std::unique_ptr<dds::Publication<helimap_msg_DeltaAck>> ack_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_LockRequest>> req_reader;
  std::unique_ptr<dds::Publication<helimap_msg_LockGrant>> grant_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_LockRelease>> rel_reader;
  std::unique_ptr<dds::Publication<helimap_msg_SharedMapDelta>> sd_writer;
  std::unique_ptr<dds::Publication<helimap_msg_MapStats>> stats_writer;

  // ---- several mergers (opt.ha): primary and standbys (docs/reliability.md) ----
  std::unique_ptr<core::MergerHa> ha;  // null: one merger per site (ha off)
  std::string term_path;
  uint64_t log_index = 0;   // primary: the last entry replicated in its term; standby: the last applied
  bool need_state = false;  // standby: the primary's whole state first
  struct LogEntry {
    uint64_t index;
    std::vector<uint8_t> entry;
  };
  std::vector<LogEntry> take_entries;  // primary: this take's applied deltas, replicated at commit
  std::deque<LogEntry> buffered;       // standby: entries that came while the state was awaited
  struct Standby {
    uint32_t term = 0;
    uint64_t acked = 0;
    bool need_state = true;
    bool behind = false;  // its ack timed out: not waited for until it has caught up
    uint64_t behind_until = 0;
    int64_t last_seen_ns = 0, state_sent_ns = INT64_MIN / 2;
  };
  std::map<uint32_t, Standby> standbys;  // primary: the standbys it has heard
  struct Waiting {
    uint64_t index;
    int64_t deadline_ns;
    std::vector<std::function<void()>> acks;
  };
  std::deque<Waiting> waiting;  // primary: acks held until a standby has the entries
  // standby: what the vehicles asked the primary, so that a takeover answers at once
  struct ShadowRequest {
    uint64_t request_id;
    int64_t lease_ns;
    uint64_t order;
  };
  std::map<uint32_t, ShadowRequest> shadow_requests;
  std::map<uint32_t, uint64_t> shadow_granted;  // the last request the primary granted, per requester
  uint64_t shadow_order = 0;
  struct ShadowDelta {
    uint64_t seq, token, version;
  };
  std::map<uint32_t, ShadowDelta> shadow_deltas;
  std::unique_ptr<dds::Publication<helimap_msg_MergerHeartbeat>> hb_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_MergerHeartbeat>> hb_reader;
  std::unique_ptr<dds::Publication<helimap_msg_MergerLog>> log_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_MergerLog>> log_reader;
  std::unique_ptr<dds::Publication<helimap_msg_MergerLogAck>> logack_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_MergerLogAck>> logack_reader;
  std::unique_ptr<dds::Publication<helimap_msg_MergerState>> state_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_MergerState>> state_reader;
  std::unique_ptr<dds::Subscription<helimap_msg_DeltaAck>> ack_shadow;
  std::unique_ptr<dds::Subscription<helimap_msg_LockGrant>> grant_shadow;
  // the roles run on the host's steady clock (not mission time): a lease between processes
  static int64_t steadyNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }
  // May this merger grant, acknowledge and publish now? (always, with one merger per site)
  bool acting() const { return !ha || ha->authoritative(steadyNs()); }

  Impl(runtime::Context& c, runtime::Health& h, Options o)
      : ctx(c),
        health(h),
        opt(std::move(o)),
        shared(opt.tree, opt.tree),
        arbiter(1, static_cast<int64_t>(opt.max_lease_s * 1e9), opt.max_lock_queue) {
    shared.setRule(opt.merge_rule, opt.forget_threshold);
  }

  ~Impl() {
    if (log) std::fclose(log);
  }

  static int64_t now() { return runtime::missionNowNs(); }

  // t_ns: when it happened (0: now); a row written after the fact (an apply, once durable) keeps it
  void logLine(const char* event, uint32_t vehicle, uint64_t token, int64_t expiry, const std::string& extra = {},
               int64_t t_ns = 0) {
    if (!log) return;
    std::fprintf(log, "%lld,%s,%u,%llu,%lld,%s\n", static_cast<long long>(t_ns ? t_ns : now()), event, vehicle,
                 static_cast<unsigned long long>(token), static_cast<long long>(expiry), extra.c_str());
    std::fflush(log);
  }

  void persistToken(uint64_t token) { io::atomicWriteFile(token_path, std::to_string(token) + "\n"); }

  void emit(const std::vector<core::LockEvent>& events) {
    if (!acting()) {
      // a primary whose authority lapsed mid-take: nothing leaves it (a later primary answers)
      if (!events.empty()) health.count("lock_events_not_primary", events.size());
      return;
    }
    for (const auto& e : events) {
      if (e.kind == core::LockEvent::Kind::kGranted) {
        // the token is durable before anyone can use it: a grant whose token cannot be saved is
        // not sent, and the lease is taken back at once (the requester asks again later)
        try {
          persistToken(e.token);
        } catch (const std::exception& x) {
          health.count("grants_not_durable");
          ctx.log.throttled(runtime::LogLevel::kError, "token",
                            "lease for vehicle " + std::to_string(e.requester) + " not granted: " + x.what());
          logLine("grant_not_durable", e.requester, e.token, e.expiry_ns);
          emit(arbiter.release(e.requester, e.token, now()));
          continue;
        }
        // the save takes milliseconds: a primary stopped during it has no authority when it resumes
        // (and a vehicle ignores a grant of an earlier term than one it has seen: DeltaClient)
        if (!acting()) {
          health.count("lock_events_not_primary");
          return;
        }
      }
      helimap_msg_LockGrant g{};
      g.requester_id = e.requester;
      g.request_id = e.request_id;
      g.token = e.token;
      g.expiry_ns = e.expiry_ns;
      g.lease_ns = e.expiry_ns > 0 ? e.expiry_ns - now() : 0;
      g.queue_position = e.queue_position;
      switch (e.kind) {
        case core::LockEvent::Kind::kGranted:
          g.status = helimap_msg_LOCK_GRANTED;
          logLine("grant", e.requester, e.token, e.expiry_ns);
          health.count("grants");
          break;
        case core::LockEvent::Kind::kQueued:
          g.status = helimap_msg_LOCK_QUEUED;
          ++lock_waits;
          break;
        case core::LockEvent::Kind::kExpired:
          g.status = helimap_msg_LOCK_EXPIRED;
          logLine("expire", e.requester, e.token, e.expiry_ns);
          health.count("expirations");
          break;
        case core::LockEvent::Kind::kReleased:
          g.status = helimap_msg_LOCK_RELEASED;
          logLine("release", e.requester, e.token, e.expiry_ns);
          break;
        case core::LockEvent::Kind::kDenied:
          g.status = helimap_msg_LOCK_DENIED;
          logLine("deny", e.requester, e.token, 0);
          break;
      }
      runtime::writeOrDrop(ctx, health, *grant_writer, g, "lock grant");  // lost: the requester asks again
    }
  }

  // May the writer of this sample speak for vehicle `vid`? A writer in partition "vehicle/N" only
  // for N (DDS Security grants a vehicle's identity its own partition alone); one in the default
  // partition only while this participant is unsecured (plain DDS tools, tests); nobody else.
  template <class R>
  bool writerMayClaim(const R& reader, const dds_sample_info_t& info, uint32_t vid, const char* what) {
    const bool ok = dds::writerMayClaim(reader, info, vid, ctx.participant.secure());
    if (!ok) {
      const auto part = reader.writerPartition(info);
      health.reject(std::string(what) + "_wrong_vehicle");
      ctx.log.throttled(runtime::LogLevel::kWarn, std::string("claim_") + what,
                        std::string(what) + " claiming vehicle " + std::to_string(vid) +
                            " from a writer in partition '" + part.value_or("<unknown writer>") + "' refused");
    }
    return ok;
  }

  void onRequest() {
    req_reader->take([&](const helimap_msg_LockRequest& r, const dds_sample_info_t& info) {
      health.count("lock_requests");
      if (!writerMayClaim(*req_reader, info, r.requester_id, "lock_request")) return;
      if (!acting()) {
        // (the grant may have come before its request: one already granted is not kept; a smaller
        // id than the last granted is a restarted vehicle's)
        if (!r.renew && r.request_id != shadow_granted[r.requester_id])
          shadow_requests[r.requester_id] = {r.request_id, r.lease_ns, ++shadow_order};
        return;
      }
      auto ev = arbiter.request(r.requester_id, r.request_id, r.lease_ns, r.renew, r.token, now());
      if (!r.renew && !ev.empty() && ev.back().kind == core::LockEvent::Kind::kDenied) health.reject("lock_queue_full");
      emit(ev);
    });
  }

  void onRelease() {
    rel_reader->take([&](const helimap_msg_LockRelease& r, const dds_sample_info_t& info) {
      if (!writerMayClaim(*rel_reader, info, r.requester_id, "lock_release")) return;
      if (!acting()) return;
      emit(arbiter.release(r.requester_id, r.token, now()));
    });
  }

  void ack(const helimap_msg_MapDelta& d, const core::AckOut& r) {
    helimap_msg_DeltaAck a{};
    a.vehicle_id = d.vehicle_id;
    a.seq = d.seq;
    a.fencing_token = d.fencing_token;
    switch (r.result) {
      case core::AckResult::kApplied:
        a.result = helimap_msg_DELTA_APPLIED;
        break;
      case core::AckResult::kDuplicate:
        a.result = helimap_msg_DELTA_DUPLICATE;
        break;
      case core::AckResult::kGap:
        a.result = helimap_msg_DELTA_GAP;
        break;
      case core::AckResult::kStaleToken:
        a.result = helimap_msg_DELTA_STALE_TOKEN;
        break;
      case core::AckResult::kInvalid:
        a.result = helimap_msg_DELTA_INVALID;
        break;
    }
    a.applied_version = r.applied_version;
    a.shared_version = r.shared_version;
    after_durable.push_back([this, a] {
      runtime::writeOrDrop(ctx, health, *ack_writer, a, "delta ack");  // lost: the client resends, answered DUPLICATE
    });
  }

  // Group commit: the deltas of one take are journaled, synced once, then acknowledged.
  std::vector<std::function<void()>> after_durable;
  // What was journaled since the last call made durable: one fsync; when the journal failed (now or
  // before), a full save instead. false (with the reason) when neither worked.
  bool makeDurable(std::string& why) {
    if (opt.journal && journal && journal->pending()) {
      const auto t0 = std::chrono::steady_clock::now();
      try {
        journal->sync();
        health.count("journal_syncs");
        health.set("journal_bytes", journal->bytes());
        if (!journal_ok) ctx.log.info("journal writable again");
        journal_ok = true;
      } catch (const std::exception& e) {
        journalFailed(e);
      }
      sync_us.add(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    }
    if (opt.journal && !journal_ok) {
      try {
        save();
      } catch (const std::exception& e) {
        health.count("save_failures");
        why = e.what();
        return false;
      }
    }
    return true;
  }
  void commit() {
    // if nothing could be made durable, nothing is acknowledged (the vehicles retry; their retries
    // are answered once a save succeeds)
    if (std::string why; !makeDurable(why)) {
      health.count("acks_withheld", after_durable.size());
      ctx.log.throttled(runtime::LogLevel::kError, "withheld",
                        "deltas applied in memory, not acknowledged until they are durable: " + why);
      after_durable.clear();
      return;
    }
    replicate();
    if (after_durable.empty()) return;
    if (ha && waitForStandby() && stepAcked() < log_index) {
      waiting.push_back(
          {log_index, steadyNs() + static_cast<int64_t>(opt.ha.standby_ack_timeout_s * 1e9), std::move(after_durable)});
      after_durable.clear();
      return;
    }
    if (ha) health.count("acks_without_standby", after_durable.size());
    release(after_durable);
  }
  void release(std::vector<std::function<void()>>& acks) {
    if (!acting()) {
      // the authority lapsed while they waited: not sent (the vehicles ask the next primary)
      health.count("acks_dropped_not_primary", acks.size());
    } else {
      for (auto& f : acks) {
        if (!acting()) {
          health.count("acks_dropped_not_primary");
          continue;
        }
        f();
      }
    }
    acks.clear();
  }
  runtime::Percentiles sync_us{1000};

  // ---- primary: replication to the standbys ----
  // the entries of this take, in the order they were applied, after they are durable here
  void replicate() {
    if (!ha || take_entries.empty()) return;
    for (auto& e : take_entries) {
      helimap_msg_MergerLog m{};
      m.merger_id = opt.ha.merger_id;
      m.term = ha->term();
      m.index = e.index;
      dds::borrow(m.entry, e.entry);
      runtime::writeOrDrop(ctx, health, *log_writer, m, "merger log");  // lost: the standby sees the gap
    }
    health.count("log_entries_sent", take_entries.size());
    take_entries.clear();
  }
  // whether a standby is in step with this primary (then acks wait for every such standby)
  bool inStep(const Standby& sb) const {
    return sb.term == ha->term() && !sb.need_state && !sb.behind &&
           steadyNs() - sb.last_seen_ns < static_cast<int64_t>(opt.ha.lease_s * 1e9);
  }
  bool waitForStandby() const {
    for (const auto& [id, sb] : standbys)
      if (inStep(sb)) return true;
    return false;
  }
  // the last entry every standby in step has confirmed (none in step: every entry)
  uint64_t stepAcked() const {
    uint64_t m = UINT64_MAX;
    for (const auto& [id, sb] : standbys)
      if (inStep(sb)) m = std::min(m, sb.acked);
    return m;
  }
  void onLogAck() {
    logack_reader->take([&](const helimap_msg_MergerLogAck& a, const dds_sample_info_t& info) {
      if (!siteWriter(*logack_reader, info, "merger_log_ack")) return;
      if (!ha || ha->role() != core::HaRole::kPrimary || a.term != ha->term()) return;
      auto& sb = standbys[a.merger_id];
      sb.acked = std::max(sb.acked, a.index);
      sb.last_seen_ns = steadyNs();
      if (sb.behind && sb.acked >= sb.behind_until) {
        sb.behind = false;
        ctx.log.info("standby merger " + std::to_string(a.merger_id) + " has caught up (entry " +
                     std::to_string(a.index) + ")");
      }
      const uint64_t all = stepAcked();
      while (!waiting.empty() && waiting.front().index <= all) {
        release(waiting.front().acks);
        waiting.pop_front();
      }
    });
  }
  // acks whose standby did not answer in time: sent without it, and that standby is left behind
  void expireWaiting() {
    const int64_t t = steadyNs();
    while (!waiting.empty() && waiting.front().deadline_ns < t) {
      for (auto& [id, sb] : standbys)
        if (!sb.behind && sb.acked < waiting.front().index) {
          sb.behind = true;
          sb.behind_until = log_index;  // in step again once it has confirmed what was sent by now
          health.count("standby_left_behind");
          ctx.log.warn("standby merger " + std::to_string(id) + " did not confirm entry " +
                       std::to_string(waiting.front().index) + " in " + std::to_string(opt.ha.standby_ack_timeout_s) +
                       " s: acknowledging without it until it catches up");
        }
      health.count("acks_without_standby", waiting.front().acks.size());
      release(waiting.front().acks);
      waiting.pop_front();
    }
  }

  // A writer of the site's own topics: a site participant (partition "site"), or any while unsecured.
  template <class R>
  bool siteWriter(const R& reader, const dds_sample_info_t& info, const char* what) {
    const bool ok = dds::writerIsSite(reader, info, ctx.participant.secure());
    if (!ok) health.reject(std::string(what) + "_not_site");
    return ok;
  }  // one journal fsync (a take's deltas)

  void onDelta() {
    delta_reader->take([&](const helimap_msg_MapDelta& d, const dds_sample_info_t& info) {
      health.in();
      const auto t0 = std::chrono::steady_clock::now();
      // a forged vehicle id gets no ack: the real vehicle would read it as its own
      if (!writerMayClaim(*delta_reader, info, d.vehicle_id, "delta")) return;
      if (!acting()) {
        // the primary answers it; kept so that a takeover can answer it at once
        shadow_deltas[d.vehicle_id] = {d.seq, d.fencing_token, d.version};
        return;
      }
      const uint64_t known =
          shared.contributions().count(d.vehicle_id) ? shared.contributions().at(d.vehicle_id).version : 0;
      auto refuse = [&](const std::string& why) {
        const std::string reason = why.substr(0, why.find(':'));
        health.reject(reason);
        ++rejected;
        ctx.log.throttled(runtime::LogLevel::kWarn, "limit_" + reason,
                          "delta of vehicle " + std::to_string(d.vehicle_id) + " refused: " + why);
        logLine("invalid", d.vehicle_id, d.fencing_token, 0, reason);
        core::AckOut bad{};
        bad.result = core::AckResult::kInvalid;
        bad.applied_version = known;
        bad.shared_version = shared.shared().version();
        ack(d, bad);
      };
      // sizes first, before anything is decoded or allocated
      if (uint64_t(d.leaves._length) + (d.leaf_encoding == 1 ? uint64_t(d.packed_leaf_count) : 0) >
          opt.limits.max_leaves) {
        refuse("too_many_leaves: " + std::to_string(d.leaves._length + d.packed_leaf_count) + " leaves, at most " +
               std::to_string(opt.limits.max_leaves) + " in one delta");
        return;
      }
      std::vector<core::DeltaLeaf> leaves;
      const auto v = dds::view<helimap_msg_MapBox>(d.leaves);
      leaves.reserve(v.size());
      for (const auto& b : v) leaves.push_back({live::coreBox(b), b.value});
      if (d.leaf_encoding == 1) {
        try {
          auto packed = link::unpackLeaves(dds::view<uint8_t>(d.packed_leaves), d.packed_leaf_count);
          leaves.insert(leaves.end(), packed.begin(), packed.end());
          health.count("packed_bytes_in", d.packed_leaves._length);
          health.count("packed_leaves_in", packed.size());
        } catch (const link::PackError& e) {
          ctx.log.throttled(runtime::LogLevel::kWarn, "packed",
                            "delta of vehicle " + std::to_string(d.vehicle_id) + " refused: " + e.what());
          health.reject("bad_packed_leaves");
          core::AckOut bad{};
          bad.result = core::AckResult::kInvalid;
          bad.applied_version =
              shared.contributions().count(d.vehicle_id) ? shared.contributions().at(d.vehicle_id).version : 0;
          ack(d, bad);
          return;
        }
      } else if (d.leaf_encoding != 0) {
        health.reject("unknown_leaf_encoding");
        core::AckOut bad{};
        bad.result = core::AckResult::kInvalid;
        ack(d, bad);
        return;
      }
      const core::DeltaIn in{d.vehicle_id, d.seq, d.fencing_token, d.base_version, d.version, leaves};
      if (const std::string why = core::checkDelta(in, opt.limits, known); !why.empty()) {
        refuse(why);
        return;
      }
      // what the leaves would cost the shared tree: off-lattice boxes are cut to the minimum cell
      double charge = 0;
      if (const std::string why = core::checkDeltaCost(leaves, opt.tree, opt.limits, &charge); !why.empty()) {
        refuse(why);
        return;
      }
      if (opt.max_leaves_per_s > 0 && !leaves.empty()) {
        const double burst = static_cast<double>(opt.limits.max_leaves);
        auto& b =
            leaf_budget.try_emplace(d.vehicle_id, opt.max_leaves_per_s, burst / opt.max_leaves_per_s).first->second;
        b.refill(now());
        // the charge: a leaf per leaf, more for costly ones (never more than the burst, or it never fits)
        charge = std::min(charge, burst);
        if (b.tokens() < charge) {
          refuse("rate_limited: " + std::to_string(leaves.size()) + " leaves (weight " +
                 std::to_string(static_cast<uint64_t>(charge)) + ") over the vehicle's " +
                 std::to_string(opt.max_leaves_per_s) + " leaves/s (try again later)");
          return;
        }
        b.take(charge);
      }
      // the lease is checked at this moment, and the row says so: the insertion that follows may outlast
      // the rest of the lease (a large delta on a slow host), but no other lease can begin before this
      // handler returns (one executor thread), so nothing is written by two holders at once
      const int64_t checked_at = now();
      const auto r = core::applyDelta(arbiter, shared, in, checked_at);
      emit(r.lock_events);
      const std::string seq = "seq=" + std::to_string(d.seq);
      switch (r.result) {
        case core::AckResult::kApplied:
          dirty = true;
          journalDelta(in);
          if (d.stamp_ns > 0 && (oldest_source_ns < 0 || d.stamp_ns < oldest_source_ns)) oldest_source_ns = d.stamp_ns;
          if (d.stamp_ns > 0) {
            const double age_us = std::max(0.0, (runtime::missionNowNs() - d.stamp_ns) * 1e-3);
            delta_age_us.add(age_us);
            stamp_to_shared.try_emplace(d.vehicle_id, 4000).first->second.add(age_us);
          }
          publish_pending = true;
          health.out();
          health.count("leaves_applied", leaves.size());
          // logged once durable (the crash test reads an "apply" row as a promise)
          after_durable.push_back([this, v = d.vehicle_id, t = d.fencing_token, at = checked_at,
                                   detail = seq + " leaves=" + std::to_string(leaves.size()) + " version=" +
                                            std::to_string(d.version)] { logLine("apply", v, t, 0, detail, at); });
          break;
        case core::AckResult::kStaleToken:
          ++rejected;
          health.reject("stale_token");
          logLine("reject_token", d.vehicle_id, d.fencing_token, 0, seq);
          ctx.log.warn("delta from vehicle " + std::to_string(d.vehicle_id) + " rejected: token " +
                       std::to_string(d.fencing_token) + " is not the current lease");
          break;
        case core::AckResult::kDuplicate:
          health.reject("duplicate");
          logLine("duplicate", d.vehicle_id, d.fencing_token, 0, seq);
          break;
        case core::AckResult::kGap:
          health.reject("gap");
          break;
        case core::AckResult::kInvalid:
          health.reject("invalid_delta");
          break;
      }
      ack(d, r);
      health.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    });
  }

  // Durable before the ack (commit() syncs once per take). A journal that cannot be written leaves
  // the merger mapping in memory (counted, logged); the next save that succeeds makes everything
  // durable again.
  bool journal_ok = true;
  void journalFailed(const std::exception& e) {
    health.count("journal_failures");
    journal_ok = false;
    health.set("durable", 0);
    ctx.log.throttled(runtime::LogLevel::kError, "journal",
                      std::string("delta applied in memory only, NOT durable until the next save: ") + e.what());
  }
  void journalDelta(const core::DeltaIn& in) {
    if (!opt.journal && !ha) return;
    auto bytes = core::encodeJournalEntry(core::JournalEntry::Kind::kDelta, in.vehicle, in.seq, in.token,
                                          in.base_version, in.version, in.leaves);
    if (ha) take_entries.push_back({++log_index, bytes});
    journalBytes(bytes);
  }
  void journalBytes(std::span<const uint8_t> bytes) {
    if (!opt.journal) return;
    try {
      if (!journal || !journal->open()) throw std::runtime_error("the journal is closed after an earlier failure");
      journal->append(bytes);
      health.count("journal_records");
    } catch (const std::exception& e) {
      journalFailed(e);
    }
  }

  // A picture of the shared map for later (history_period_s): the shared tree alone, encoded here,
  // written (atomically) and the oldest beyond history_keep removed on history_writer's thread, so
  // that its fsync holds up neither this executor nor, through it, anyone waiting on a grant; a
  // failure is counted and logged, and never stops the mapping.
  uint64_t history_version = 0;
  std::unique_ptr<io::BackgroundWriter> history_writer;
  void writeHistory() {
    if (!history_writer) {
      const std::string dir = opt.state_dir + "/history";
      const uint32_t keep = opt.history_keep;
      history_writer = std::make_unique<io::BackgroundWriter>(2, [dir, keep](const std::string&) {
        // the newest `keep`, by when they were written (earlier missions' copies go first)
        std::vector<std::pair<std::filesystem::file_time_type, std::filesystem::path>> copies;
        std::error_code ec;
        for (const auto& e : std::filesystem::directory_iterator(dir, ec))
          if (e.path().extension() == ".hmap" && e.path().filename().string().rfind("shared_", 0) == 0)
            copies.emplace_back(e.last_write_time(ec), e.path());
        if (copies.size() <= keep) return;
        std::sort(copies.begin(), copies.end());
        for (size_t i = 0; i + keep < copies.size(); ++i) std::filesystem::remove(copies[i].second, ec);
      });
    }
    const auto r = history_writer->take();
    if (r.written) health.count("history_snapshots", r.written);
    if (r.dropped) health.count("history_dropped", r.dropped);
    for (const auto& e : r.errors) {
      health.count("history_failures");
      ctx.log.throttled(runtime::LogLevel::kError, "history", "history snapshot not written: " + e);
    }
    if (!acting() || shared.shared().leafCount() == 0 || history_version == packedVersion()) return;
    try {
      char name[64];
      std::snprintf(name, sizeof name, "/history/shared_%012lld.hmap",
                    static_cast<long long>(std::max<int64_t>(0, now() / 1000000)));
      history_writer->write(opt.state_dir + name, core::encodeMap(shared.shared()));
      history_version = packedVersion();
    } catch (const std::exception& e) {
      health.count("history_failures");
      ctx.log.throttled(runtime::LogLevel::kError, "history", std::string("history snapshot not encoded: ") + e.what());
    }
  }

  uint64_t journal_generation = 0;
  bool journal_unreadable = false;  // at start: then nothing may replace it (no saves) until a restart reads it
  bool state_unreadable = false;    // the same for shared.hmap
  void save() {
    if (journal_unreadable || state_unreadable)
      throw std::runtime_error(std::string("not saving over the ") + (state_unreadable ? "shared map" : "journal") +
                               " that could not be read at start");
    io::atomicWriteFile(state_path, core::encodeShared(shared, arbiter.nextToken()));
    dirty = false;
    last_save = std::chrono::steady_clock::now();
    health.count("saves");
    // the map holds everything journaled: a fresh journal (a crash before this leaves the old one,
    // whose deltas replay as duplicates of the map's versions)
    if (opt.journal) {
      if (!journal) journal = std::make_unique<io::JournalFile>(opt.state_dir + "/shared.journal");
      journal->reset(++journal_generation);
      health.count("journal_resets");
      health.set("journal_bytes", journal->bytes());
    }
    health.set("durable", 1);
    journal_ok = true;
  }

  // The journal on top of the loaded map: every delta applied since the last save, in order;
  // one the map already holds is a duplicate by its version and changes nothing.
  void replayJournal() {
    journal = std::make_unique<io::JournalFile>(opt.state_dir + "/shared.journal");
    io::JournalFile::Recovered r;
    try {
      r = journal->recover();
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the journal (kept as it is, not replaced until it can be read): ") +
                    e.what());
      health.reject("journal_unreadable");
      journal_unreadable = true;
      journal.reset();
      return;
    }
    if (!r.write_error.empty())
      ctx.log.error("journal replayed, but it cannot take appends (" + r.write_error + "): not durable until a save");
    if (r.foreign) {
      ctx.log.error("the journal is not a journal; moved to " + r.quarantined_to);
      health.reject("journal_foreign");
    }
    if (r.torn_bytes > 0) {
      ctx.log.warn("journal: " + std::to_string(r.torn_bytes) + " bytes after the last whole record cut off (" +
                   r.tail_error + ")");
      health.count("journal_torn_bytes", r.torn_bytes);
    }
    journal_generation = r.generation;
    size_t applied = 0, duplicates = 0, bad = 0;
    for (const auto& rec : r.records) {
      try {
        const auto e = core::decodeJournalEntry(rec);
        if (e.kind != core::JournalEntry::Kind::kDelta) throw core::MapFormatError("not a delta entry");
        switch (shared.apply(e.vehicle, e.base_version, e.version, e.leaves)) {
          case core::DeltaResult::kApplied:
            ++applied;
            break;
          case core::DeltaResult::kDuplicate:
            ++duplicates;
            break;
          default:
            ++bad;
        }
      } catch (const core::MapFormatError& e) {
        ++bad;
        ctx.log.throttled(runtime::LogLevel::kError, "journal_entry",
                          std::string("journal entry skipped: ") + e.what());
      }
    }
    health.count("journal_replayed", applied);
    health.count("journal_replay_duplicates", duplicates);
    if (bad) health.reject("journal_bad_entries", bad);
    if (r.existed)
      ctx.log.info("journal replayed: " + std::to_string(applied) + " deltas applied, " + std::to_string(duplicates) +
                   " already in the map, " + std::to_string(bad) + " skipped");
    if (applied) dirty = true;
  }

  void load() {
    uint64_t next = 1;
    try {
      if (auto t = io::readFile(token_path, 64))
        next = std::strtoull(std::string(t->begin(), t->end()).c_str(), nullptr, 10) + 1;
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the token file: ") + e.what());
    }
    std::optional<std::vector<uint8_t>> bytes;
    try {
      bytes = io::readFile(state_path);
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the shared map (kept as it is, not saved over): ") + e.what());
      state_unreadable = true;
    }
    if (bytes) {
      try {
        auto d = core::decodeShared(*bytes, opt.tree);
        shared = std::move(d.map);
        shared.setRule(opt.merge_rule, opt.forget_threshold);
        next = std::max(next, d.next_token);
        ctx.log.info("reloaded " + state_path + ": " + std::to_string(shared.shared().leafCount()) + " leaves, " +
                     std::to_string(shared.mirrors().size()) + " vehicles");
        health.count("reloads");
      } catch (const core::MapFormatError& e) {
        const std::string q = io::quarantine(state_path);
        ctx.log.error("shared map " + state_path + " rejected (" + e.what() + "); moved to " + q + ", starting empty");
      }
    }
    arbiter = core::LockArbiter(next, static_cast<int64_t>(opt.max_lease_s * 1e9), opt.max_lock_queue);
    if (opt.journal) {
      replayJournal();
      // the replayed deltas into the map, and a fresh journal; when that cannot be saved, the
      // recovered journal takes the next deltas after its last whole record
      try {
        save();
      } catch (const std::exception& e) {
        ctx.log.error(std::string("cannot save the shared map at start: ") + e.what());
        health.count("save_failures");
      }
    }
    if (!opt.ha.enabled) bumpEpoch();  // with several mergers: at each takeover
    if (opt.ha.enabled) {
      uint32_t term = 0;
      try {
        if (auto t = io::readFile(term_path, 64))
          term = static_cast<uint32_t>(std::strtoul(std::string(t->begin(), t->end()).c_str(), nullptr, 10));
      } catch (const std::exception& e) {
        ctx.log.error(std::string("cannot read the term file: ") + e.what());
      }
      saved_term = term;
      core::HaOptions h;
      h.merger_id = opt.ha.merger_id;
      h.prefer_primary = opt.ha.prefer_primary;
      h.lease_ns = static_cast<int64_t>(opt.ha.lease_s * 1e9);
      ha = std::make_unique<core::MergerHa>(h, term, steadyNs());
    }
  }

  // ---- roles ----
  std::string versionsText() const {
    std::string versions = "versions=";
    for (const auto& [v, c] : shared.contributions())
      versions += std::to_string(v) + ":" + std::to_string(c.version) + " ";
    return versions;
  }
  void heartbeat() {
    helimap_msg_MergerHeartbeat b{};
    b.merger_id = opt.ha.merger_id;
    b.term = ha->term();
    b.role = static_cast<uint8_t>(ha->role());
    b.log_index = log_index;
    b.need_state = ha->role() == core::HaRole::kStandby && need_state;
    b.stamp_ns = now();
    b.starting = ha->starting();
    b.epoch = std::max(epoch, seen_epoch);
    if (ha->role() == core::HaRole::kPrimary) {
      const int64_t t = steadyNs();
      ha->sent(t);
      // a primary whose authority was not renewed (it lapsed, or its first heartbeat came too late)
      // does not announce itself: its next tick makes it a candidate
      if (!ha->authoritative(t)) return;
    }
    runtime::writeOrDrop(ctx, health, *hb_writer, b, "merger heartbeat");
    health.set("ha_role", static_cast<int64_t>(ha->role()));
    health.set("ha_term", ha->term());
  }
  uint64_t ha_ticks = 0;
  void haTick() {
    const auto c = ha->tick(steadyNs());
    handle(c);  // a change writes its heartbeat at once
    if (!c && ++ha_ticks % 4 == 0) heartbeat();
    if (ha->role() == core::HaRole::kPrimary && ha_ticks % 4 == 0) sendStates();
  }
  void onHeartbeat() {
    hb_reader->take([&](const helimap_msg_MergerHeartbeat& b, const dds_sample_info_t& info) {
      if (b.merger_id == opt.ha.merger_id) return;  // our own
      if (!siteWriter(*hb_reader, info, "merger_heartbeat")) return;
      if (b.role > 2) {
        health.reject("merger_heartbeat_bad_role");
        return;
      }
      const auto role = static_cast<core::HaRole>(b.role);
      seen_epoch = std::max(seen_epoch, b.epoch);
      handle(ha->onBeat({b.merger_id, b.term, role, b.starting}, steadyNs()));
      if (ha->highestTerm() > saved_term) saveTerm();  // a restart never takes over with an older term
      if (role == core::HaRole::kStandby && ha->role() == core::HaRole::kPrimary) {
        auto& sb = standbys[b.merger_id];
        sb.term = b.term;
        sb.need_state = b.need_state;
        sb.last_seen_ns = steadyNs();
      }
    });
  }
  // primary: the whole state to a standby that asks for it (at most once a second each)
  void sendStates() {
    const int64_t t = steadyNs();
    for (auto& [id, sb] : standbys) {
      if (!sb.need_state || sb.term != ha->term() || t - sb.state_sent_ns < 1'000'000'000) continue;
      sb.state_sent_ns = t;
      auto bytes = core::encodeShared(shared, arbiter.nextToken());
      helimap_msg_MergerState m{};
      m.for_merger = id;
      m.merger_id = opt.ha.merger_id;
      m.term = ha->term();
      m.index = log_index;
      dds::borrow(m.state, bytes);
      runtime::writeOrDrop(ctx, health, *state_writer, m, "merger state");
      health.count("states_sent");
      ctx.log.info("sent the whole state to standby merger " + std::to_string(id) + " (" +
                   std::to_string(bytes.size()) + " bytes, entry " + std::to_string(log_index) + ")");
    }
  }
  void handle(const core::HaChange& c) {
    using K = core::HaChange::Kind;
    if (!c) return;
    switch (c.kind) {
      case K::kPromoted:
        promote();
        ctx.log.info("primary in term " + std::to_string(c.term) + ": " + c.why);
        break;
      case K::kStandby:
        // a new primary (or the first): its whole state first, then its entries
        need_state = true;
        buffered.clear();
        log_index = 0;
        saveTerm();
        stepDown("standby", c.why);
        break;
      case K::kCandidate:
      case K::kYielded:
        need_state = true;
        stepDown(c.kind == K::kYielded ? "yield" : "candidate", c.why);
        break;
      case K::kNone:
        break;
    }
    health.count(std::string("ha_") + (c.kind == K::kPromoted ? "takeovers" : "changes"));
  }
  void stepDown(const char* event, const std::string& why) {
    size_t dropped = after_durable.size();
    after_durable.clear();
    for (auto& w : waiting) dropped += w.acks.size();
    waiting.clear();
    take_entries.clear();
    standbys.clear();
    if (dropped) health.count("acks_dropped_not_primary", dropped);
    logLine(event, ha->primaryId(), ha->term(), 0, why.substr(0, why.find(',')));
    ctx.log.warn(std::string(event) + " (term " + std::to_string(ha->term()) + "): " + why);
    heartbeat();
  }
  // The standby takes over: a term past every term seen, saved before it acts; tokens of the
  // term (its high bits); a new epoch (replicas resynchronise); what the vehicles asked the old
  // primary and it did not answer is answered now.
  // the latest term known, so that a restart never takes over with an earlier one
  uint32_t saved_term = 0;
  uint32_t seen_epoch = 0;  // the latest epoch another merger's heartbeat carried
  void saveTerm() {
    try {
      io::atomicWriteFile(term_path, std::to_string(ha->highestTerm()) + "\n");
      saved_term = ha->highestTerm();
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot save the term (going on in memory): ") + e.what());
      health.count("save_failures");
    }
  }
  void promote() {
    saveTerm();
    arbiter = core::LockArbiter(std::max(arbiter.nextToken(), core::MergerHa::tokenBase(ha->term())),
                                static_cast<int64_t>(opt.max_lease_s * 1e9), opt.max_lock_queue);
    bumpEpoch();
    published_version = 0;
    publish_pending = true;
    log_index = 0;
    need_state = false;
    buffered.clear();
    standbys.clear();
    logLine("takeover", opt.ha.merger_id, arbiter.nextToken(), 0, versionsText());
    heartbeat();
    // vehicles waiting for a grant, in the order they asked
    std::vector<std::pair<uint64_t, uint32_t>> order;
    for (const auto& [v, r] : shadow_requests) order.push_back({r.order, v});
    std::sort(order.begin(), order.end());
    for (const auto& [o, v] : order) {
      const auto& r = shadow_requests[v];
      emit(arbiter.request(v, r.request_id, r.lease_ns, false, 0, now()));
    }
    shadow_requests.clear();
    // deltas the old primary did not acknowledge: held here (replicated) -> duplicate; else the
    // lease they were sent under is gone -> stale token (the vehicle asks again at once)
    for (const auto& [v, d] : shadow_deltas) {
      helimap_msg_DeltaAck a{};
      a.vehicle_id = v;
      a.seq = d.seq;
      a.fencing_token = d.token;
      a.applied_version = shared.vehicleVersion(v);
      a.result = a.applied_version >= d.version && a.applied_version > 0 ? helimap_msg_DELTA_DUPLICATE
                                                                         : helimap_msg_DELTA_STALE_TOKEN;
      a.shared_version = shared.shared().version();
      runtime::writeOrDrop(ctx, health, *ack_writer, a, "delta ack");
      health.count("takeover_answers");
    }
    shadow_deltas.clear();
  }
  void onAckShadow() {
    ack_shadow->take([&](const helimap_msg_DeltaAck& a, const dds_sample_info_t&) {
      if (ha->role() == core::HaRole::kPrimary) return;
      auto it = shadow_deltas.find(a.vehicle_id);
      if (it != shadow_deltas.end() && it->second.seq == a.seq) shadow_deltas.erase(it);
    });
  }
  void onGrantShadow() {
    grant_shadow->take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
      if (ha->role() == core::HaRole::kPrimary) return;
      if (g.status != helimap_msg_LOCK_GRANTED && g.status != helimap_msg_LOCK_DENIED) return;
      shadow_granted[g.requester_id] = g.request_id;
      auto it = shadow_requests.find(g.requester_id);
      if (it != shadow_requests.end() && it->second.request_id == g.request_id) shadow_requests.erase(it);
    });
  }

  // ---- standby: the primary's entries and state ----
  bool applyEntry(std::span<const uint8_t> bytes) {
    try {
      const auto e = core::decodeJournalEntry(bytes);
      if (e.kind != core::JournalEntry::Kind::kDelta) throw core::MapFormatError("not a delta entry");
      const auto r = shared.apply(e.vehicle, e.base_version, e.version, e.leaves);
      if (r != core::DeltaResult::kApplied && r != core::DeltaResult::kDuplicate) return false;
      if (r == core::DeltaResult::kApplied) {
        dirty = true;
        journalBytes(bytes);
      }
      return true;
    } catch (const core::MapFormatError& e) {
      ctx.log.throttled(runtime::LogLevel::kError, "log_entry", std::string("merger log entry refused: ") + e.what());
      health.reject("merger_log_bad_entry");
      return false;
    }
  }
  void onLog() {
    const uint64_t before = log_index;
    log_reader->take([&](const helimap_msg_MergerLog& m, const dds_sample_info_t& info) {
      if (!siteWriter(*log_reader, info, "merger_log")) return;
      if (ha->role() != core::HaRole::kStandby || m.term != ha->term() || m.merger_id != ha->primaryId()) return;
      const auto bytes = dds::view<uint8_t>(m.entry);
      if (need_state) {
        if (buffered.size() < 65536) buffered.push_back({m.index, {bytes.begin(), bytes.end()}});
        return;
      }
      if (m.index <= log_index) return;  // had it
      if (m.index != log_index + 1 || !applyEntry(bytes)) {
        // a lost entry, or one this map cannot take: the whole state again
        ctx.log.warn("merger log: entry " + std::to_string(m.index) + " after " + std::to_string(log_index) +
                     " cannot be applied: asking the primary for its whole state");
        health.count("log_gaps");
        need_state = true;
        buffered.clear();
        buffered.push_back({m.index, {bytes.begin(), bytes.end()}});
        return;
      }
      log_index = m.index;
      health.count("log_entries_applied");
    });
    if (log_index != before) ackLog();
  }
  // durable first (one sync per take), then confirmed
  bool ackLog() {
    // (an append to a missing or closed journal has already marked it failed: makeDurable saves)
    if (std::string why; !makeDurable(why)) {
      ctx.log.throttled(runtime::LogLevel::kError, "log_ack",
                        "merger log entries not confirmed, not durable here: " + why);
      return false;  // not confirmed: the primary leaves this standby behind
    }
    helimap_msg_MergerLogAck a{};
    a.merger_id = opt.ha.merger_id;
    a.term = ha->term();
    a.index = log_index;
    runtime::writeOrDrop(ctx, health, *logack_writer, a, "merger log ack");
    return true;
  }
  void onState() {
    state_reader->take([&](const helimap_msg_MergerState& m, const dds_sample_info_t& info) {
      if (!siteWriter(*state_reader, info, "merger_state")) return;
      if (m.for_merger != opt.ha.merger_id || ha->role() != core::HaRole::kStandby || !need_state ||
          m.term != ha->term() || m.merger_id != ha->primaryId())
        return;
      try {
        auto d = core::decodeShared(dds::view<uint8_t>(m.state), opt.tree);
        shared = std::move(d.map);
        shared.setRule(opt.merge_rule, opt.forget_threshold);
      } catch (const core::MapFormatError& e) {
        ctx.log.error(std::string("the primary's state refused: ") + e.what());
        health.reject("merger_state_bad");
        return;
      }
      log_index = m.index;
      need_state = false;
      dirty = true;
      size_t replayed = 0;
      for (const auto& e : buffered) {
        if (e.index <= log_index) continue;
        if (e.index != log_index + 1 || !applyEntry(e.entry)) {
          need_state = true;
          break;
        }
        log_index = e.index;
        ++replayed;
      }
      buffered.clear();
      bool durable = true;
      try {
        save();
      } catch (const std::exception& e) {
        durable = false;
        health.count("save_failures");
        ctx.log.error(std::string("cannot save the state taken from the primary (not confirmed): ") + e.what());
      }
      health.count("states_installed");
      ctx.log.info("standby: took the primary's state (" + std::to_string(shared.shared().leafCount()) +
                   " leaves, entry " + std::to_string(m.index) + ", " + std::to_string(replayed) +
                   " entries after it)");
      logLine("state", ha->primaryId(), ha->term(), 0, versionsText());
      if (durable) ackLog();
      heartbeat();
    });
  }

  void bumpEpoch() {
    try {
      if (auto e = io::readFile(epoch_path, 64))
        epoch = std::max(epoch,
                         static_cast<uint32_t>(std::strtoul(std::string(e->begin(), e->end()).c_str(), nullptr, 10)));
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the epoch file: ") + e.what());
    }
    epoch = std::max(epoch, seen_epoch);  // past every epoch of another merger (several per site)
    ++epoch;
    try {
      io::atomicWriteFile(epoch_path, std::to_string(epoch) + "\n");  // durable before any version of it is published
    } catch (const std::exception& e) {
      // a disk that cannot be written: go on in memory with an epoch no earlier start can have had
      // (the seconds of the clock, when later than the saved one)
      epoch = std::max<uint32_t>(epoch, static_cast<uint32_t>(std::time(nullptr)));
      ctx.log.error(std::string("cannot save the epoch (going on with epoch ") + std::to_string(epoch) +
                    ", from the clock): " + e.what());
      health.count("save_failures");
    }
  }

  // A SharedMapDelta right after an applied delta, rate-limited.
  void publishSoon() {
    if (!publish_pending || !acting()) return;
    if (runtime::missionSteadyNs() - last_publish_ns < static_cast<int64_t>(opt.publish_min_interval_s * 1e9)) return;
    publishDelta();
  }

  void publishDelta() {
    // conglomerated first (incremental: only what changed), so replicas get the merged leaves and the
    // fewest of them, not fragments the next conglomeration would replace
    if (publish_pending) health.count("merges", shared.conglomerate());
    const core::KdTree& t = shared.shared();
    publish_pending = false;
    last_publish_ns = runtime::missionSteadyNs();
    std::vector<helimap_msg_MapBox> leaves;
    t.changedSince(published_version, [&](const core::Leaf& l) { leaves.push_back(live::wireBox(l.box, l.value)); });
    if (!leaves.empty() || published_version == 0) {
      // base 0: the leaves are the whole map (the first delta of this epoch)
      helimap_msg_SharedMapDelta d{};
      d.version = packedVersion();
      d.base_version = published_version == 0 ? 0 : (static_cast<uint64_t>(epoch) << 32) | published_version;
      d.map_id = 0;
      d.stamp_ns = now();
      d.source_stamp_ns = oldest_source_ns > 0 ? oldest_source_ns : 0;
      oldest_source_ns = -1;
      dds::borrow(d.leaves, leaves);
      // lost: a subscriber sees the next delta's version gap and asks for a snapshot
      runtime::writeOrDrop(ctx, health, *sd_writer, d, "shared map delta");
      published_version = t.version();
      health.count("shared_deltas");
    }
  }

  void publish() {
    if (!acting()) return;
    publishDelta();
    reportAges();
    const core::KdTree& t = shared.shared();
    std::vector<helimap_msg_VehicleContribution> vc;
    for (const auto& [v, c] : shared.contributions()) vc.push_back({v, c.deltas, c.leaves, c.version});
    helimap_msg_MapStats s{};
    s.map_id = 0;
    s.version = packedVersion();
    s.stamp_ns = now();
    s.leaves = t.leafCount();
    s.nodes = t.nodeCount();
    s.memory_bytes = shared.memoryBytes();
    s.lock_waits = lock_waits;
    s.deltas_rejected = rejected;
    dds::borrow(s.contributions, vc);
    runtime::writeOrDrop(ctx, health, *stats_writer, s, "map stats");
    health.set("shared_leaves", t.leafCount());
    health.set("snapshot_requests", snapshots->counters().requests);
    health.set("snapshot_requests_rate_limited", snapshots->counters().rate_limited);
    health.set("queries", queries->counters().requests);
    health.set("query_errors", queries->counters().errors);
    health.set("queries_rate_limited", queries->counters().rate_limited);
    health.set("lock_waits", lock_waits);
  }
};

MapMerger::MapMerger(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), impl_(std::make_unique<Impl>(ctx_, health_, std::move(o))) {}
MapMerger::~MapMerger() = default;

void MapMerger::configure(dds::Executor& exec) {
  auto& im = *impl_;
  auto& p = ctx_.participant;
  std::filesystem::create_directories(im.opt.state_dir);
  im.state_path = im.opt.state_dir + "/shared.hmap";
  im.token_path = im.opt.state_dir + "/lock_token";
  im.log_path = im.opt.state_dir + "/lock_log.csv";
  im.epoch_path = im.opt.state_dir + "/epoch";
  im.term_path = im.opt.state_dir + "/term";
  im.load();
  if (im.opt.lock_log) {
    const bool fresh = !std::filesystem::exists(im.log_path);
    im.log = std::fopen(im.log_path.c_str(), "a");
    if (im.log && fresh) std::fprintf(im.log, "t_ns,event,vehicle,token,expiry_ns,detail\n");
    // what the map holds of each vehicle after the reload and the journal (the crash test compares
    // it with the versions applied before)
    im.logLine("start", 0, im.arbiter.nextToken(), 0, im.versionsText());
  }
  const auto all = dds::profiles::delta();
  im.delta_reader = std::make_unique<dds::Subscription<helimap_msg_MapDelta>>(p, dds::topics::kMapDelta, all);
  im.ack_writer = std::make_unique<dds::Publication<helimap_msg_DeltaAck>>(p, dds::topics::kDeltaAck, all);
  const auto lockq = dds::profiles::lock();
  im.req_reader = std::make_unique<dds::Subscription<helimap_msg_LockRequest>>(p, dds::topics::kLockRequest, lockq);
  im.grant_writer = std::make_unique<dds::Publication<helimap_msg_LockGrant>>(p, dds::topics::kLockGrant, lockq);
  im.rel_reader = std::make_unique<dds::Subscription<helimap_msg_LockRelease>>(p, dds::topics::kLockRelease, lockq);
  const auto sdq = dds::profiles::sharedDelta();
  im.sd_writer = std::make_unique<dds::Publication<helimap_msg_SharedMapDelta>>(p, dds::topics::kSharedMapDelta, sdq);
  const auto statq = dds::profiles::stats();
  im.stats_writer = std::make_unique<dds::Publication<helimap_msg_MapStats>>(p, dds::topics::kMapStats, statq);

  // the live map: snapshots for late joiners, queries on the shared map (map 0)
  im.snapshots = std::make_unique<live::SnapshotServer>(p, exec, 0, [this] {
    auto& i = *impl_;
    return std::make_pair(core::encodeMap(i.shared.shared(), "map=shared\n"), i.packedVersion());
  });
  im.queries = std::make_unique<live::QueryServer>(
      p, exec, 0, [this](const core::QueryRequest& r) { return core::answer(impl_->shared.shared(), r); },
      [this] { return impl_->packedVersion(); }, live::QueryBudget{im.opt.query_cpu_share});
  if (im.ha) {
    // only the primary answers (two answers to one request would confuse a client)
    im.snapshots->setServing([this] { return impl_->acting(); });
    im.queries->setServing([this] { return impl_->acting(); });
    const auto hbq = dds::profiles::mergerHeartbeat();
    const auto lq = dds::profiles::mergerLog();
    im.hb_writer =
        std::make_unique<dds::Publication<helimap_msg_MergerHeartbeat>>(p, dds::topics::kMergerHeartbeat, hbq);
    im.hb_reader =
        std::make_unique<dds::Subscription<helimap_msg_MergerHeartbeat>>(p, dds::topics::kMergerHeartbeat, hbq);
    im.log_writer = std::make_unique<dds::Publication<helimap_msg_MergerLog>>(p, dds::topics::kMergerLog, lq);
    im.log_reader = std::make_unique<dds::Subscription<helimap_msg_MergerLog>>(p, dds::topics::kMergerLog, lq);
    const auto one = dds::profiles::mergerLog(1);
    im.logack_writer = std::make_unique<dds::Publication<helimap_msg_MergerLogAck>>(p, dds::topics::kMergerLogAck, one);
    im.logack_reader =
        std::make_unique<dds::Subscription<helimap_msg_MergerLogAck>>(p, dds::topics::kMergerLogAck, one);
    im.state_writer = std::make_unique<dds::Publication<helimap_msg_MergerState>>(p, dds::topics::kMergerState, one);
    im.state_reader = std::make_unique<dds::Subscription<helimap_msg_MergerState>>(p, dds::topics::kMergerState, one);
    // best effort: a standby that is stopped must not hold the primary's acks and grants back (a
    // lost one only makes a takeover answer a little less at once)
    dds::Qos shadow_acks = all, shadow_grants = lockq;
    shadow_acks.bestEffort().keepLast(256);
    shadow_grants.bestEffort().keepLast(256);
    im.ack_shadow =
        std::make_unique<dds::Subscription<helimap_msg_DeltaAck>>(p, dds::topics::kDeltaAck, all, shadow_acks);
    im.grant_shadow =
        std::make_unique<dds::Subscription<helimap_msg_LockGrant>>(p, dds::topics::kLockGrant, lockq, shadow_grants);
    exec.add(*im.hb_reader, {[this] { impl_->onHeartbeat(); }, nullptr, nullptr});
    exec.add(*im.log_reader, {[this] { impl_->onLog(); }, nullptr, nullptr});
    exec.add(*im.logack_reader, {[this] { impl_->onLogAck(); }, nullptr, nullptr});
    exec.add(*im.state_reader, {[this] { impl_->onState(); }, nullptr, nullptr});
    exec.add(*im.ack_shadow, {[this] { impl_->onAckShadow(); }, nullptr, nullptr});
    exec.add(*im.grant_shadow, {[this] { impl_->onGrantShadow(); }, nullptr, nullptr});
    exec.every(std::chrono::nanoseconds(im.ha->tickPeriodNs()), [this] { impl_->haTick(); });
    im.heartbeat();
    ctx_.log.info("merger " + std::to_string(im.opt.ha.merger_id) + " of several (lease " +
                  std::to_string(im.opt.ha.lease_s) + " s, prefers " +
                  (im.opt.ha.prefer_primary ? "primary" : "standby") +
                  "): a candidate until it hears a primary or the lease passes");
  }
  exec.add(*im.req_reader, {[this] { impl_->onRequest(); }, nullptr, nullptr});
  exec.add(*im.rel_reader, {[this] { impl_->onRelease(); }, nullptr, nullptr});
  exec.add(*im.delta_reader, {[this] {
                                impl_->onDelta();
                                impl_->commit();
                                impl_->publishSoon();
                              },
                              nullptr, nullptr});
  // lease expiry and the publish throttle are in mission time (runtime/mission_clock.hpp)
  exec.every(runtime::toReal(std::chrono::milliseconds(20)), [this] {
    if (impl_->ha) impl_->expireWaiting();
    if (impl_->acting()) impl_->emit(impl_->arbiter.tick(Impl::now()));
    impl_->publishSoon();
  });
  exec.every(runtime::toRealSeconds(im.opt.conglomerate_period_s),
             [this] { health_.count("merges", impl_->shared.conglomerate()); });
  exec.every(runtime::toRealSeconds(im.opt.publish_period_s), [this] { impl_->publish(); });
  if (im.opt.history_period_s > 0)
    exec.every(runtime::toRealSeconds(im.opt.history_period_s), [this] { impl_->writeHistory(); });
  runtime::everySave(exec, ctx_, health_, im.dirty, im.last_save, im.opt.save_interval_s, [this] { impl_->save(); });
}

void MapMerger::deactivate() {
  auto& i = *impl_;
  i.shared.conglomerate();
  try {
    i.save();
    ctx_.log.info("saved " + i.state_path + ": " + std::to_string(i.shared.shared().leafCount()) + " leaves");
  } catch (const std::exception& e) {
    ctx_.log.error(std::string("final save failed: ") + e.what());
  }
  i.logLine("stop", 0, i.arbiter.nextToken(), 0);
  i.reportAges();  // for the Diagnostics that follow deactivate
  char b[200];
  for (const auto& [v, a] : i.stamp_to_shared) {
    std::snprintf(b, sizeof b,
                  "vehicle %u: oldest laser sample of an applied delta -> shared map: p50 %.0f ms, p99 %.0f ms, max "
                  "%.0f ms (%llu deltas)",
                  v, a.at(0.5) / 1000, a.at(0.99) / 1000, a.max() / 1000, static_cast<unsigned long long>(a.count()));
    ctx_.log.info(b);
  }
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<MapMerger, Options>(
      "map_merger", "helimap-map-merger",
      "The site's shared map of all vehicles and the locking arbiter that guards it.", false, &describe);
}

}  // namespace helimap::map_merger

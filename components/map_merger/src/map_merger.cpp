#include "helimap/map_merger/map_merger.hpp"

#include "helimap/core/link_budget.hpp"

#include "helimap/core/delta_client.hpp"
#include "helimap/core/journal.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/journal_file.hpp"
#include "helimap/link/leaf_pack.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>

namespace helimap::map_merger {

void describe(config::Schema& s, Options& o) {
  s.section("tree", [&](config::Schema& t) { config::describe(t, o.tree); });
  s.field("state_dir", o.state_dir, "directory of durable state (shared map, token, lock log)");
  s.field("save_interval_s", o.save_interval_s, "save the shared map this often", {0.1, 1e6});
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
  s.field("max_lock_queue", o.max_lock_queue, "requesters that may wait for the lock at once; more are denied",
          {1, 1e6});
  s.field("journal", o.journal,
          "journal every applied delta (fsynced) before acknowledging it; replayed at start (false: a crash loses "
          "what was acknowledged since the last save)");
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
    for (const auto& [v, a] : stamp_to_shared)
      runtime::reportPercentiles(health, "stamp_to_shared", a, "_v" + std::to_string(v));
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
      auto ev = arbiter.request(r.requester_id, r.request_id, r.lease_ns, r.renew, r.token, now());
      if (!r.renew && !ev.empty() && ev.back().kind == core::LockEvent::Kind::kDenied) health.reject("lock_queue_full");
      emit(ev);
    });
  }

  void onRelease() {
    rel_reader->take([&](const helimap_msg_LockRelease& r, const dds_sample_info_t& info) {
      if (!writerMayClaim(*rel_reader, info, r.requester_id, "lock_release")) return;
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
  void commit() {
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
      // the journal failed: a save makes everything durable at once; if that fails too, nothing is
      // acknowledged (the vehicles retry; their retries are answered once a save succeeds)
      try {
        save();
      } catch (const std::exception& e) {
        health.count("save_failures");
        health.count("acks_withheld", after_durable.size());
        ctx.log.throttled(
            runtime::LogLevel::kError, "withheld",
            std::string("deltas applied in memory, not acknowledged until they are durable: ") + e.what());
        after_durable.clear();
        return;
      }
    }
    for (auto& f : after_durable) f();
    after_durable.clear();
  }
  runtime::Percentiles sync_us{1000};  // one journal fsync (a take's deltas)

  void onDelta() {
    delta_reader->take([&](const helimap_msg_MapDelta& d, const dds_sample_info_t& info) {
      health.in();
      const auto t0 = std::chrono::steady_clock::now();
      // a forged vehicle id gets no ack: the real vehicle would read it as its own
      if (!writerMayClaim(*delta_reader, info, d.vehicle_id, "delta")) return;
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
      const auto r = core::applyDelta(arbiter, shared, in, now());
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
          after_durable.push_back([this, v = d.vehicle_id, t = d.fencing_token, at = now(),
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
    if (!opt.journal) return;
    try {
      if (!journal || !journal->open()) throw std::runtime_error("the journal is closed after an earlier failure");
      journal->append(core::encodeJournalEntry(core::JournalEntry::Kind::kDelta, in.vehicle, in.seq, in.token,
                                               in.base_version, in.version, in.leaves));
      health.count("journal_records");
    } catch (const std::exception& e) {
      journalFailed(e);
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
    try {
      if (auto e = io::readFile(epoch_path, 64))
        epoch = static_cast<uint32_t>(std::strtoul(std::string(e->begin(), e->end()).c_str(), nullptr, 10));
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the epoch file: ") + e.what());
    }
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
    if (!publish_pending) return;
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
  im.load();
  if (im.opt.lock_log) {
    const bool fresh = !std::filesystem::exists(im.log_path);
    im.log = std::fopen(im.log_path.c_str(), "a");
    if (im.log && fresh) std::fprintf(im.log, "t_ns,event,vehicle,token,expiry_ns,detail\n");
    // what the map holds of each vehicle after the reload and the journal (the crash test compares
    // it with the versions applied before)
    std::string versions = "versions=";
    for (const auto& [v, c] : im.shared.contributions())
      versions += std::to_string(v) + ":" + std::to_string(c.version) + " ";
    im.logLine("start", 0, im.arbiter.nextToken(), 0, versions);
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
      [this] { return impl_->packedVersion(); });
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
    impl_->emit(impl_->arbiter.tick(Impl::now()));
    impl_->publishSoon();
  });
  exec.every(runtime::toRealSeconds(im.opt.conglomerate_period_s),
             [this] { health_.count("merges", impl_->shared.conglomerate()); });
  exec.every(runtime::toRealSeconds(im.opt.publish_period_s), [this] { impl_->publish(); });
  exec.every(std::chrono::milliseconds(200), [this] {
    auto& i = *impl_;
    if (i.dirty && std::chrono::steady_clock::now() - i.last_save >
                       std::chrono::milliseconds(static_cast<int64_t>(i.opt.save_interval_s * 1000))) {
      try {
        i.save();
      } catch (const std::exception& e) {
        health_.count("save_failures");
        ctx_.log.throttled(runtime::LogLevel::kError, "save",
                           std::string("save failed (mapping goes on in memory, retried): ") + e.what());
      }
    }
  });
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

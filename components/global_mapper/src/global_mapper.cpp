#include "helimap/global_mapper/global_mapper.hpp"

#include "helimap/core/delta_client.hpp"
#include "helimap/core/input_checks.hpp"
#include "helimap/core/journal.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/journal_file.hpp"
#include "helimap/link/leaf_pack.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <ctime>
#include <map>
#include <optional>
#include <sstream>

namespace helimap::global_mapper {

core::GlobalStageOptions stageOptions(const Options& o) {
  core::GlobalStageOptions g;
  g.tree = o.tree;
  g.conglomerate_every = o.conglomerate_every;
  g.apply_evicted = o.apply_evicted;
  return g;
}

void describe(config::Schema& s, Options& o) {
  s.section("tree", [&](config::Schema& t) { config::describe(t, o.tree); });
  s.field("conglomerate_every", o.conglomerate_every, "conglomerate every N snapshots", {1, 1e6});
  s.field("apply_evicted", o.apply_evicted, "apply the cells leaving the local grid (set mode)");
  s.field("map_file", o.map_file, "saved map (empty: <state_dir>/vehicle<N>.hmap)");
  s.field("state_dir", o.state_dir, "directory of durable state");
  s.field("save_interval_s", o.save_interval_s, "save the map this often", {0.1, 1e6});
  s.field("delta_period_s", o.delta_period_s,
          "offer changes to the merger as snapshots bring them, at most this often (and retry on this clock)",
          {0.01, 1e6});
  s.field("lease_s", o.lease_s, "lease to request from the arbiter", {0.05, 60});
  s.field("lock_timeout_s", o.lock_timeout_s, "drop a lock request not granted in this time", {0.1, 600});
  s.field("send_deltas", o.send_deltas, "send deltas to the merger");
  s.field("final_flush_s", o.final_flush_s, "at shutdown, wait this long for the last delta's ack", {0, 600});
  s.section("link", [&](config::Schema& l) {
    l.field("budget_bytes_per_s", o.link.budget_bytes_per_s,
            "bytes per second the vehicle -> site deltas may use (0: no budget, every change at once)", {0, 1e10});
    l.field("burst_s", o.link.burst_s, "the budget may be saved up for this long", {0.01, 600});
    l.field("region_m", o.link.region_m, "edge of a dirty region (a multiple of the tree's min cell)", {0.01, 1000});
    l.field("near_vehicle_m", o.link.near_vehicle_m, "occupied changes this close to the vehicle go first", {0, 1e5});
    l.field("overhead_bytes", o.link.overhead_bytes, "bytes counted per piece beyond its payload (headers, lock)",
            {0, 1e6});
    l.field("reserved_bytes_per_s", o.link.reserved_bytes_per_s,
            "of the budget, left to what DDS sends anyway (discovery, liveliness)", {0, 1e10});
  });
  s.field("compress", o.compress, "send the leaves packed (byte-shuffled, zstd)");
  s.field("journal", o.journal,
          "journal every applied snapshot (fsynced before a delta carries it), replayed at start (false: a crash "
          "loses what was sent since the last save)");
}

namespace {
std::map<std::string, std::string> parseMeta(const std::string& m) {
  std::map<std::string, std::string> out;
  std::istringstream in(m);
  for (std::string line; std::getline(in, line);) {
    const auto eq = line.find('=');
    if (eq != std::string::npos) out[line.substr(0, eq)] = line.substr(eq + 1);
  }
  return out;
}
uint64_t metaNum(const std::map<std::string, std::string>& m, const char* k) {
  auto it = m.find(k);
  return it == m.end() ? 0 : std::strtoull(it->second.c_str(), nullptr, 10);
}
}  // namespace

struct GlobalMapper::Impl {
  runtime::Context& ctx;
  runtime::Health& health;
  Options opt;
  core::GlobalPipeline pipeline;
  std::string path;
  uint32_t incarnation = 0;
  std::unique_ptr<io::JournalFile> journal;  // null: off
  uint64_t journal_generation = 0;           // the saved map's; its journal has the same
  bool journal_ok = true;
  std::optional<core::DeltaClient> client;  // built once the incarnation is known (load)
  int64_t oldest_unsent_ns = -1;            // stamp of the oldest snapshot not yet in a delta
  bool dirty = false;
  std::chrono::steady_clock::time_point last_save = std::chrono::steady_clock::now();
  dds::Executor* exec = nullptr;
  std::vector<core::ValuedBox> boxes;

  std::unique_ptr<dds::Subscription<helimap_msg_LocalMapSnapshot>> snap_reader;
  std::unique_ptr<dds::Publication<helimap_msg_MapDelta>> delta_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_DeltaAck>> ack_reader;
  std::unique_ptr<dds::Publication<helimap_msg_LockRequest>> req_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_LockGrant>> grant_reader;
  std::unique_ptr<dds::Publication<helimap_msg_LockRelease>> rel_writer;
  std::unique_ptr<dds::Publication<helimap_msg_MapStats>> stats_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_NavState>> nav_reader;

  // the budgeted link (opt.link.budget_bytes_per_s > 0)
  std::optional<core::LinkPlanner> planner;
  std::optional<core::TokenBucket> bucket;
  uint32_t marked_tree = 0;  // tree changes up to this version are in the planner
  uint64_t mark_seq = 0;
  double pack_ratio = 0.5;  // packed / raw bytes of the last piece (estimate for the next)
  core::Vec3 position = core::Vec3::Zero();
  uint64_t wire_bytes = 0;  // payload bytes handed to DDS (raw or packed)
  bool budgeted() const { return opt.link.budget_bytes_per_s > 0; }

  Impl(runtime::Context& c, runtime::Health& h, Options o)
      : ctx(c), health(h), opt(std::move(o)), pipeline(stageOptions(opt)) {}

  core::KdTree& tree() { return pipeline.tree(); }
  core::MapVersion version() {
    if (!budgeted()) return {incarnation, tree().version()};
    // budgeted: versions count pieces; "changes" while regions wait and the bucket allows
    const auto a = core::MapVersion::unpack(client ? client->acked() : 0);
    const uint32_t acked = a.incarnation == incarnation ? a.tree : 0;
    const bool more = planner && planner->pending() && bucket && bucket->canSend();
    // a new piece always gets a number never sent before: a piece applied whose ack was lost
    // must not come back as a DUPLICATE of new content (its regions were restored and resent)
    return {incarnation, more ? planner->nextPiece(acked) : acked};
  }
  // the tree's changes since the last look go into the planner
  void markChanges() {
    if (!budgeted()) return;
    const uint32_t v = tree().version();
    if (v == marked_tree) return;
    ++mark_seq;
    tree().changedSince(marked_tree, [&](const core::Leaf& l) { planner->mark(l.box, mark_seq); });
    marked_tree = v;
  }
  // the client's timeouts run on this host's monotonic clock (never a remote one), at mission
  // speed: a lease's lease_ns is mission time, as the merger's arbiter counts it
  static int64_t now() { return runtime::missionSteadyNs(); }
  // the link budget is bytes per real second of the radio, at any mission speed
  static int64_t realNow() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }

  bool journal_unreadable = false;
  void save() {
    if (journal_unreadable) throw std::runtime_error("not saving over the journal that could not be read at start");
    std::ostringstream meta;
    const uint64_t gen = journal_generation + 1;
    meta << "vehicle_id=" << ctx.vehicle_id << "\nincarnation=" << incarnation
         << "\nseq=" << (client ? client->seq() : 0) << "\nacked_version=" << (client ? client->acked() : 0)
         << "\njournal_generation=" << gen << "\n";
    const auto bytes = core::encodeMap(tree(), meta.str());
    io::atomicWriteFile(path, bytes);
    health.count("saves");
    dirty = false;
    last_save = std::chrono::steady_clock::now();
    // the map holds everything journaled; the old journal (generation gen - 1) no longer applies
    journal_generation = gen;
    if (opt.journal) {
      if (!journal) journal = std::make_unique<io::JournalFile>(path + ".journal");
      journal->reset(gen);
      health.count("journal_resets");
      health.set("journal_bytes", journal->bytes());
    }
    if (!journal_ok) ctx.log.info("journal writable again");
    journal_ok = true;
    health.set("durable", 1);
  }

  void journalFailed(const std::exception& e) {
    health.count("journal_failures");
    journal_ok = false;
    health.set("durable", 0);
    ctx.log.throttled(runtime::LogLevel::kError, "journal",
                      std::string("map changes kept in memory only, NOT durable until the next save: ") + e.what());
  }
  // an applied snapshot into the journal (durable at the next sync, before a delta leaves)
  void journalSnapshot(bool evicted, const std::vector<core::ValuedBox>& b) {
    if (!opt.journal) return;
    try {
      if (!journal || !journal->open()) throw std::runtime_error("the journal is closed after an earlier failure");
      std::vector<core::DeltaLeaf> leaves;
      leaves.reserve(b.size());
      for (const auto& x : b) leaves.push_back({x.box, x.value});
      journal->append(
          core::encodeJournalEntry(evicted ? core::JournalEntry::Kind::kEvicted : core::JournalEntry::Kind::kWindow,
                                   ctx.vehicle_id, 0, 0, 0, 0, leaves));
      health.count("journal_records");
    } catch (const std::exception& e) {
      journalFailed(e);
    }
  }
  // true when what a delta would carry is durable (journal synced, or saved in the map)
  bool journalSync() {
    if (!opt.journal) return true;
    if (journal_ok && journal && journal->open()) {
      if (!journal->pending()) return true;
      try {
        journal->sync();
        health.set("journal_bytes", journal->bytes());
        return true;
      } catch (const std::exception& e) {
        journalFailed(e);
      }
    }
    try {
      save();  // everything at once
      return true;
    } catch (const std::exception& e) {
      health.count("save_failures");
      return false;
    }
  }

  // The journal of this map's generation on top of it: the snapshots applied since it was saved.
  void replayJournal(uint64_t generation) {
    journal = std::make_unique<io::JournalFile>(path + ".journal");
    io::JournalFile::Recovered r;
    try {
      r = journal->recover();
    } catch (const std::exception& e) {
      // kept as it is: the map is not saved over it (a save would replace the journal) until a
      // restart can read it
      ctx.log.error(std::string("cannot read the journal (kept, not replaced): ") + e.what());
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
    if (!r.existed || r.records.empty()) return;
    if (r.generation != generation) {
      // older: saved into the map already (a crash between the save and the reset); newer: the map it
      // follows is gone (quarantined or removed): its changes alone are not a map
      ctx.log.info("journal of generation " + std::to_string(r.generation) + " does not follow the map's " +
                   std::to_string(generation) + ": " + std::to_string(r.records.size()) + " records not replayed");
      health.count("journal_stale_records", r.records.size());
      journal.reset();  // not this map's: nothing more goes into it (the next save starts a fresh one)
      return;
    }
    size_t applied = 0, bad = 0;
    std::vector<core::ValuedBox> b;
    for (const auto& rec : r.records) {
      try {
        const auto e = core::decodeJournalEntry(rec);
        if (e.kind == core::JournalEntry::Kind::kDelta || e.vehicle != ctx.vehicle_id)
          throw core::MapFormatError("not a snapshot entry of this vehicle");
        b.clear();
        for (const auto& l : e.leaves) b.push_back({l.box, l.value});
        if (e.kind == core::JournalEntry::Kind::kEvicted)
          pipeline.applyEvicted(b);
        else
          pipeline.applyWindow(b);
        ++applied;
      } catch (const core::MapFormatError& e) {
        ++bad;
        ctx.log.throttled(runtime::LogLevel::kError, "journal_entry",
                          std::string("journal entry skipped: ") + e.what());
      }
    }
    health.count("journal_replayed", applied);
    if (bad) health.reject("journal_bad_entries", bad);
    ctx.log.info("journal replayed: " + std::to_string(applied) + " snapshots, " + std::to_string(bad) + " skipped");
  }

  void load() {
    std::optional<std::vector<uint8_t>> bytes;
    uint64_t seq = 0;
    try {
      bytes = io::readFile(path);
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the saved map: ") + e.what());
    }
    if (bytes) {
      try {
        auto d = core::decodeMap(*bytes);
        tree() = std::move(d.tree);
        const auto m = parseMeta(d.metadata);
        incarnation = static_cast<uint32_t>(metaNum(m, "incarnation"));
        seq = metaNum(m, "seq");
        journal_generation = metaNum(m, "journal_generation");
        ctx.log.info("reloaded " + path + ": " + std::to_string(tree().leafCount()) + " leaves, incarnation " +
                     std::to_string(incarnation));
        health.count("reloads");
      } catch (const core::MapFormatError& e) {
        const std::string q = io::quarantine(path);
        ctx.log.error("saved map " + path + " rejected (" + e.what() + "); moved to " + q + ", starting empty");
        health.reject("corrupt_map_file");
      }
    }
    if (opt.journal) replayJournal(journal_generation);
    ++incarnation;
    // the merger's copy is unknown after a restart: the client resyncs fully
    core::DeltaClientOptions co;
    co.lease_ns = static_cast<int64_t>(opt.lease_s * 1e9);
    co.lock_timeout_ns = static_cast<int64_t>(opt.lock_timeout_s * 1e9);
    client.emplace(co, incarnation, seq);
    health.set("link_budget_bytes_per_s", static_cast<uint64_t>(opt.link.budget_bytes_per_s));
    if (budgeted()) {
      planner.emplace(opt.link);
      bucket.emplace(opt.link.deltaRate(), opt.link.burst_s);
      // the site's copy is unknown (it may hold an older incarnation's cells): everything, by priority
      planner->markAll(tree(), ++mark_seq, true);
      marked_tree = tree().version();
    }
    try {
      save();  // the new incarnation is durable before any delta uses it
    } catch (const std::exception& e) {
      // a disk that cannot be written: map in memory, under an incarnation an earlier start is
      // unlikely to have used (a jump well inside the merger's max_incarnation_jump)
      incarnation += 1 + static_cast<uint32_t>(std::time(nullptr) % 4096);
      client.emplace(co, incarnation, seq);
      ctx.log.error(std::string("cannot save the map at start (mapping in memory, incarnation ") +
                    std::to_string(incarnation) + "): " + e.what());
      health.count("save_failures");
    }
  }

  void onSnapshot() {
    snap_reader->take([&](const helimap_msg_LocalMapSnapshot& s, const dds_sample_info_t&) {
      if (s.vehicle_id != ctx.vehicle_id) return;
      const auto t0 = std::chrono::steady_clock::now();
      const auto v = dds::view<helimap_msg_MapBox>(s.boxes);
      // the same limits as the site puts on a delta (docs/security.md), before anything is allocated
      core::DeltaLimits lim;
      lim.max_leaves = size_t(1) << 22;
      auto refuse = [&](const std::string& why) {
        health.reject("snapshot_" + why.substr(0, why.find(':')));
        ctx.log.throttled(runtime::LogLevel::kWarn, "snapshot_check", "a LocalMapSnapshot refused: " + why);
      };
      if (v.size() > lim.max_leaves) {
        refuse("too_many_leaves: " + std::to_string(v.size()) + " boxes");
        return;
      }
      if (const std::string why = core::checkSnapshotHeader(s.kind, s.stamp_ns, s.oldest_sample_stamp_ns,
                                                            s.origin_ned_m, s.cell_size_m, s.dims, s.value_kind);
          !why.empty()) {
        refuse(why);
        return;
      }
      boxes.clear();
      boxes.reserve(v.size());
      for (const auto& b : v) boxes.push_back({live::coreBox(b), b.value});
      for (size_t i = 0; i < boxes.size(); ++i)
        if (const std::string why = core::checkLeaf(boxes[i].box, boxes[i].value, lim, i); !why.empty()) {
          refuse(why);
          return;
        }
      {
        std::vector<core::DeltaLeaf> cells;
        cells.reserve(boxes.size());
        for (const auto& b : boxes) cells.push_back({b.box, b.value});
        if (const std::string why = core::checkDeltaCost(cells, opt.tree, lim); !why.empty()) {
          refuse(why);
          return;
        }
      }
      const uint64_t bad0 = pipeline.stats().bad_boxes, merges0 = pipeline.stats().merges;
      const auto version0 = tree().version();
      const size_t n =
          s.kind == helimap_msg_SNAPSHOT_EVICTED ? pipeline.applyEvicted(boxes) : pipeline.applyWindow(boxes);
      if (pipeline.stats().bad_boxes > bad0) health.reject("bad_box", pipeline.stats().bad_boxes - bad0);
      if (pipeline.stats().merges > merges0) health.count("merges", pipeline.stats().merges - merges0);
      health.in(n);
      // the oldest sample behind the change (older mappers send 0: then the snapshot's own stamp)
      const int64_t origin_ns = s.oldest_sample_stamp_ns > 0 ? s.oldest_sample_stamp_ns : s.stamp_ns;
      // only a snapshot that changed the map dates the next delta (boxes that set what the tree holds do not)
      if (tree().version() != version0 && (oldest_unsent_ns < 0 || origin_ns < oldest_unsent_ns))
        oldest_unsent_ns = origin_ns;
      if (tree().version() != version0) journalSnapshot(s.kind == helimap_msg_SNAPSHOT_EVICTED, boxes);
      dirty = dirty || n > 0;
      health.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      health.set("leaves", tree().leafCount());
      health.set("memory_bytes", tree().memoryBytes());
    });
  }

  bool hasChanges() {
    if (budgeted()) {
      markChanges();
      return (planner->pending() || planner->inFlightRegions() > 0) || client->acked() == 0;
    }
    return client->hasChanges({incarnation, pipeline.tree().version()});
  }
  bool idle() const { return client->state() == core::DeltaClient::State::kIdle; }

  // A write that DDS flow control blocked past max_blocking (a merger busy or gone) is not fatal:
  // counted and dropped; the delta client asks again on its own time-outs (lock request, ack).
  template <class W, class T>
  void writeOrDrop(W& w, const T& sample, const char* what) {
    runtime::writeOrDrop(ctx, health, w, sample, what);
  }

  void carryOut(const core::ClientActions& a) {
    using E = core::ClientActions::Event;
    for (auto e : a.events) {
      switch (e) {
        case E::kRequested:
          health.count("lock_requests");
          break;
        case E::kGranted:
          health.count("lock_grants");
          health.count("lock_wait_ms", static_cast<uint64_t>(a.lock_wait_ns / 1'000'000));
          break;
        case E::kSent:
          break;
        case E::kApplied:
          health.count("deltas_applied");
          if (planner) planner->commit();
          break;
        case E::kDuplicate:
          health.count("deltas_duplicate");
          if (planner) planner->commit();  // the site had it already
          break;
        case E::kGap:
          health.count("deltas_gap");
          if (planner) {
            planner->restore();
            // the site holds less than we thought (a merger restored older state): everything again
            planner->markAll(tree(), ++mark_seq, true);
          }
          break;
        case E::kStaleToken:
          ctx.log.warn("delta rejected: stale fencing token " + std::to_string(client->token()));
          health.count("deltas_stale_token");
          if (planner) planner->restore();
          break;
        case E::kInvalid:
          health.count("deltas_invalid");
          if (planner) planner->restore();
          break;
        case E::kLeaseExpired:
          ctx.log.warn("lease " + std::to_string(client->token()) + " expired before the delta was acknowledged");
          health.count("lease_expired");
          if (planner) planner->restore();
          break;
        case E::kRequestTimeout:
          ctx.log.warn("lock not granted in time; retrying");
          health.count("lock_timeouts");
          break;
        case E::kAckTimeout:
          ctx.log.warn("delta not acknowledged; retrying");
          health.count("lock_timeouts");
          if (planner) planner->restore();
          break;
        case E::kStaleGrant:
          ctx.log.warn("a grant of an earlier merger term ignored (a replaced primary's)");
          health.count("stale_grants");
          break;
      }
    }
    if (a.request) {
      helimap_msg_LockRequest r{};
      r.requester_id = ctx.vehicle_id;
      r.request_id = a.request->request_id;
      r.lease_ns = a.request->lease_ns;
      writeOrDrop(*req_writer, r, "lock request");
    }
    if (a.delta) sendDelta(*a.delta);
    if (a.release) {
      helimap_msg_LockRelease r{};
      r.requester_id = ctx.vehicle_id;
      r.token = a.release->token;
      writeOrDrop(*rel_writer, r, "lock release");
    }
  }

  int64_t last_offer_ns = INT64_MIN / 2;  // now()'s clock
  // changes are offered as soon as a snapshot brings some, at most every delta_period_s (mission time)
  void offerSoon() {
    if (now() - last_offer_ns < static_cast<int64_t>(opt.delta_period_s * 1e9)) return;
    offer();
  }
  void offer() {
    if (!opt.send_deltas) return;
    last_offer_ns = now();
    if (budgeted()) {
      bucket->refill(realNow());
      markChanges();
    }
    carryOut(client->tick(now(), version()));
  }

  void sendDelta(const core::DeltaOut& out) {
    // what this delta carries is durable before the merger can acknowledge it; when it cannot be
    // made so, the delta waits (the client retries after its ack timeout)
    if (!journalSync()) {
      health.count("deltas_withheld");
      ctx.log.throttled(runtime::LogLevel::kError, "withheld", "a delta waits: its changes cannot be made durable");
      return;
    }
    std::vector<core::DeltaLeaf> changed;
    if (budgeted()) {
      // the most urgent regions that fit what the bucket holds
      bucket->refill(realNow());
      const double room = std::max(0.0, bucket->tokens() - static_cast<double>(opt.link.overhead_bytes));
      const double per_leaf = link::kRecordBytes * (opt.compress ? pack_ratio : 1.0);
      const size_t max_leaves = std::max<size_t>(16, static_cast<size_t>(room / std::max(1.0, per_leaf)));
      auto piece = planner->take(tree(), position, max_leaves);
      changed = std::move(piece.leaves);
      health.set("link_dirty_regions", planner->dirtyRegions());
      health.count("link_coarse_regions", piece.coarse_regions);
    } else {
      tree().changedSince(out.since_tree, [&](const core::Leaf& l) { changed.push_back({l.box, l.value}); });
    }
    std::vector<helimap_msg_MapBox> leaves;
    std::vector<uint8_t> packed;
    if (opt.compress && !changed.empty()) {
      packed = link::packLeaves(changed);
      pack_ratio = static_cast<double>(packed.size()) / (changed.size() * link::kRecordBytes);
    } else {
      leaves.reserve(changed.size());
      for (const auto& l : changed) leaves.push_back(live::wireBox(l.box, l.value));
    }
    const size_t payload = packed.empty() ? leaves.size() * link::kRecordBytes : packed.size();
    wire_bytes += payload;
    health.set("link_payload_bytes", wire_bytes);
    health.count("leaves_raw_bytes", changed.size() * link::kRecordBytes);
    if (bucket) bucket->take(static_cast<double>(payload + opt.link.overhead_bytes));
    if (planner) planner->sentPiece(core::MapVersion::unpack(out.version).tree);
    helimap_msg_MapDelta d{};
    d.vehicle_id = ctx.vehicle_id;
    d.seq = out.seq;
    d.fencing_token = out.token;
    d.base_version = out.base_version;
    d.version = out.version;
    // the age of the oldest change it carries: the merger measures snapshot -> shared map
    d.stamp_ns = oldest_unsent_ns >= 0 ? oldest_unsent_ns : runtime::missionNowNs();
    // a budgeted piece may leave changes behind: they keep their date until the last of them is sent
    if (!budgeted() || planner->dirtyRegions() == 0) oldest_unsent_ns = -1;
    dds::borrow(d.leaves, leaves);
    if (!packed.empty()) {
      d.leaf_encoding = 1;
      d.packed_leaf_count = static_cast<uint32_t>(changed.size());
      dds::borrow(d.packed_leaves, packed);
    }
    writeOrDrop(*delta_writer, d, "delta");
    health.count("deltas_sent");
    health.count("leaves_sent", changed.size());
  }

  void onGrant() {
    grant_reader->take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
      if (g.requester_id != ctx.vehicle_id) return;
      core::GrantIn in{};
      switch (g.status) {
        case helimap_msg_LOCK_GRANTED:
          in.status = core::GrantStatus::kGranted;
          break;
        case helimap_msg_LOCK_EXPIRED:
          in.status = core::GrantStatus::kExpired;
          break;
        case helimap_msg_LOCK_QUEUED:
          in.status = core::GrantStatus::kQueued;
          break;
        case helimap_msg_LOCK_RELEASED:
          in.status = core::GrantStatus::kReleased;
          break;
        default:
          in.status = core::GrantStatus::kDenied;
          break;
      }
      in.request_id = g.request_id;
      in.token = g.token;
      carryOut(client->onGrant(in, now(), version()));
    });
  }

  void onAck() {
    ack_reader->take([&](const helimap_msg_DeltaAck& a, const dds_sample_info_t&) {
      if (a.vehicle_id != ctx.vehicle_id) return;
      core::AckIn in{};
      in.seq = a.seq;
      switch (a.result) {
        case helimap_msg_DELTA_APPLIED:
          in.result = core::AckResult::kApplied;
          break;
        case helimap_msg_DELTA_DUPLICATE:
          in.result = core::AckResult::kDuplicate;
          break;
        case helimap_msg_DELTA_GAP:
          in.result = core::AckResult::kGap;
          break;
        case helimap_msg_DELTA_STALE_TOKEN:
          in.result = core::AckResult::kStaleToken;
          break;
        default:
          in.result = core::AckResult::kInvalid;
          break;
      }
      in.applied_version = a.applied_version;
      carryOut(client->onAck(in, now()));
    });
  }
};

GlobalMapper::GlobalMapper(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), impl_(std::make_unique<Impl>(ctx_, health_, std::move(o))) {}
GlobalMapper::~GlobalMapper() = default;

void GlobalMapper::configure(dds::Executor& exec) {
  auto& im = *impl_;
  auto& p = ctx_.participant;
  im.path = im.opt.map_file.empty() ? im.opt.state_dir + "/vehicle" + std::to_string(ctx_.vehicle_id) + ".hmap"
                                    : im.opt.map_file;
  im.load();
  im.snap_reader = std::make_unique<dds::Subscription<helimap_msg_LocalMapSnapshot>>(
      p, dds::topics::kLocalMap, dds::profiles::snapshot(), dds::profiles::snapshot());
  const auto all = dds::profiles::delta();
  im.delta_writer = std::make_unique<dds::Publication<helimap_msg_MapDelta>>(p, dds::topics::kMapDelta, all);
  im.ack_reader = std::make_unique<dds::Subscription<helimap_msg_DeltaAck>>(p, dds::topics::kDeltaAck, all);
  const auto lockq = dds::profiles::lock();
  im.req_writer = std::make_unique<dds::Publication<helimap_msg_LockRequest>>(p, dds::topics::kLockRequest, lockq);
  im.grant_reader = std::make_unique<dds::Subscription<helimap_msg_LockGrant>>(p, dds::topics::kLockGrant, lockq);
  im.rel_writer = std::make_unique<dds::Publication<helimap_msg_LockRelease>>(p, dds::topics::kLockRelease, lockq);
  const auto statq = dds::profiles::stats();
  im.stats_writer = std::make_unique<dds::Publication<helimap_msg_MapStats>>(p, dds::topics::kMapStats, statq);

  if (im.budgeted()) {
    // the vehicle's own position ranks the occupied changes near it first
    im.nav_reader = std::make_unique<dds::Subscription<helimap_msg_NavState>>(
        p, dds::topics::kNavState, dds::profiles::nav(), dds::profiles::nav(16));
    exec.add(*im.nav_reader, {[this] {
                                impl_->nav_reader->take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) {
                                  const core::Vec3 pos(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
                                  if (m.vehicle_id == ctx_.vehicle_id && pos.allFinite()) impl_->position = pos;
                                });
                              },
                              nullptr, nullptr});
  }
  im.exec = &exec;
  exec.add(*im.snap_reader, {[this] {
                               impl_->onSnapshot();
                               if (impl_->dirty) impl_->offerSoon();
                             },
                             nullptr, nullptr});
  exec.add(*im.grant_reader, {[this] { impl_->onGrant(); }, nullptr, nullptr});
  exec.add(*im.ack_reader, {[this] { impl_->onAck(); }, nullptr, nullptr});
  exec.every(
      runtime::toRealSeconds(im.opt.delta_period_s), [this] { impl_->offer(); },
      runtime::toRealSeconds(im.opt.delta_period_s / 5));
  runtime::everySave(exec, ctx_, health_, im.dirty, im.last_save, im.opt.save_interval_s, [this] { impl_->save(); });
  exec.every(
      std::chrono::seconds(1),
      [this] {
        auto& i = *impl_;
        helimap_msg_MapStats s{};
        s.map_id = ctx_.vehicle_id;
        s.version = i.version().packed();
        s.stamp_ns = runtime::missionNowNs();
        s.leaves = i.tree().leafCount();
        s.nodes = i.tree().nodeCount();
        s.memory_bytes = i.tree().memoryBytes();
        runtime::writeOrDrop(i.ctx, i.health, *i.stats_writer, s, "map stats");
      },
      std::chrono::milliseconds(250));
}

void GlobalMapper::deactivate() {
  auto& i = *impl_;
  i.onSnapshot();  // what is still queued
  i.pipeline.conglomerate();
  if (i.opt.send_deltas && i.exec && i.opt.final_flush_s > 0) {
    try {
      i.save();  // durable before a long flush (a budgeted backlog) that a stop timeout may cut short
    } catch (const std::exception& e) {
      ctx_.log.error(std::string("save before the final flush failed: ") + e.what());
    }
    // the last changes reach the merger before we go (a clean stop loses nothing)
    const bool done = i.exec->spinUntil(
        [&] {
          if (i.idle() && i.hasChanges()) i.offer();
          return i.idle() && !i.hasChanges();
        },
        std::chrono::milliseconds(static_cast<int64_t>(i.opt.final_flush_s * 1000)));
    ctx_.log.info(done ? "final delta acknowledged" : "final delta not acknowledged in time");
  }
  if (i.planner) {
    const auto& st = i.planner->stats();
    char b[320];
    std::snprintf(b, sizeof b,
                  "link: %llu pieces, %llu payload bytes for %llu raw bytes, %llu coarse regions refined later, "
                  "%zu regions left",
                  static_cast<unsigned long long>(st.pieces), static_cast<unsigned long long>(i.wire_bytes),
                  static_cast<unsigned long long>(health_.counter("leaves_raw_bytes")),
                  static_cast<unsigned long long>(st.coarse_sent), i.planner->dirtyRegions());
    ctx_.log.info(b);
  }
  try {
    i.save();
    ctx_.log.info("saved " + i.path + ": " + std::to_string(i.tree().leafCount()) + " leaves");
  } catch (const std::exception& e) {
    ctx_.log.error(std::string("final save failed: ") + e.what());
  }
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<GlobalMapper, Options>(
      "global_mapper", "helimap-global-mapper",
      "Keeps the vehicle's kd-tree global map, saves it, and sends MapDelta to the merger under a lease.", true,
      &describe);
}

}  // namespace helimap::global_mapper

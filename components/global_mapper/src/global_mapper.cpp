#include "helimap/global_mapper/global_mapper.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/runtime/files.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <map>
#include <sstream>

namespace helimap::global_mapper {

void describe(config::Schema& s, Options& o) {
  s.section("tree", [&](config::Schema& t) { config::describe(t, o.tree); });
  s.field("conglomerate_every", o.conglomerate_every, "conglomerate every N snapshots", {1, 1e6});
  s.field("apply_evicted", o.apply_evicted, "apply the cells leaving the local grid (set mode)");
  s.field("map_file", o.map_file, "saved map (empty: <state_dir>/vehicle<N>.hmap)");
  s.field("state_dir", o.state_dir, "directory of durable state");
  s.field("save_interval_s", o.save_interval_s, "save the map this often", {0.1, 1e6});
  s.field("delta_period_s", o.delta_period_s, "offer changes to the merger this often", {0.01, 1e6});
  s.field("lease_s", o.lease_s, "lease to request from the arbiter", {0.05, 60});
  s.field("lock_timeout_s", o.lock_timeout_s, "drop a lock request not granted in this time", {0.1, 600});
  s.field("send_deltas", o.send_deltas, "send deltas to the merger");
  s.field("final_flush_s", o.final_flush_s, "at shutdown, wait this long for the last delta's ack", {0, 600});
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
  core::KdTree tree;
  std::string path;
  uint64_t incarnation = 0;
  uint64_t seq = 0;
  uint64_t acked_version = 0;  // (incarnation << 32 | tree version) the merger holds; 0: needs a full resync
  uint64_t snapshots = 0;
  int64_t oldest_unsent_ns = -1;  // stamp of the oldest snapshot not yet in a delta
  bool dirty = false;
  // lock state machine
  enum class Lock { kIdle, kRequested, kHeld, kAwaitAck } lock = Lock::kIdle;
  uint64_t request_id = 0, token = 0, inflight_version = 0, inflight_seq = 0;
  std::chrono::steady_clock::time_point lock_since{};
  std::chrono::steady_clock::time_point last_save = std::chrono::steady_clock::now();
  dds::Executor* exec = nullptr;

  std::unique_ptr<dds::Subscription<helimap_msg_LocalMapSnapshot>> snap_reader;
  std::unique_ptr<dds::Publication<helimap_msg_MapDelta>> delta_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_DeltaAck>> ack_reader;
  std::unique_ptr<dds::Publication<helimap_msg_LockRequest>> req_writer;
  std::unique_ptr<dds::Subscription<helimap_msg_LockGrant>> grant_reader;
  std::unique_ptr<dds::Publication<helimap_msg_LockRelease>> rel_writer;
  std::unique_ptr<dds::Publication<helimap_msg_MapStats>> stats_writer;

  Impl(runtime::Context& c, runtime::Health& h, Options o) : ctx(c), health(h), opt(std::move(o)), tree(opt.tree) {}

  uint64_t fullVersion() const { return (incarnation << 32) | tree.version(); }

  void save() {
    std::ostringstream meta;
    meta << "vehicle_id=" << ctx.vehicle_id << "\nincarnation=" << incarnation << "\nseq=" << seq
         << "\nacked_version=" << acked_version << "\n";
    const auto bytes = core::encodeMap(tree, meta.str());
    runtime::atomicWriteFile(path, bytes);
    health.count("saves");
    dirty = false;
    last_save = std::chrono::steady_clock::now();
  }

  void load() {
    std::optional<std::vector<uint8_t>> bytes;
    try {
      bytes = runtime::readFile(path);
    } catch (const std::exception& e) {
      ctx.log.error(std::string("cannot read the saved map: ") + e.what());
    }
    if (bytes) {
      try {
        auto d = core::decodeMap(*bytes);
        tree = std::move(d.tree);
        const auto m = parseMeta(d.metadata);
        incarnation = metaNum(m, "incarnation");
        seq = metaNum(m, "seq");
        ctx.log.info("reloaded " + path + ": " + std::to_string(tree.leafCount()) + " leaves, incarnation " +
                     std::to_string(incarnation));
        health.count("reloads");
      } catch (const core::MapFormatError& e) {
        const std::string q = runtime::quarantine(path);
        ctx.log.error("saved map " + path + " rejected (" + e.what() + "); moved to " + q + ", starting empty");
        health.reject("corrupt_map_file");
      }
    }
    ++incarnation;
    acked_version = 0;  // the merger's copy is unknown after a restart: resync fully
    save();             // the new incarnation is durable before any delta uses it
  }

  void onSnapshot() {
    snap_reader->take([&](const helimap_msg_LocalMapSnapshot& s, const dds_sample_info_t&) {
      if (s.vehicle_id != ctx.vehicle_id) return;
      const bool evicted = s.kind == helimap_msg_SNAPSHOT_EVICTED;
      if (evicted && (!opt.apply_evicted || opt.tree.add_mode == core::AddMode::kAdd)) return;
      const auto t0 = std::chrono::steady_clock::now();
      const auto boxes = dds::view<helimap_msg_MapBox>(s.boxes);
      for (const auto& b : boxes) {
        core::Box box{core::Vec3(b.lo_m[0], b.lo_m[1], b.lo_m[2]), core::Vec3(b.hi_m[0], b.hi_m[1], b.hi_m[2])};
        if (!tree.addBox(box, b.value)) health.reject("bad_box");
      }
      health.in(boxes.size());
      if (oldest_unsent_ns < 0) oldest_unsent_ns = s.stamp_ns;
      dirty = true;
      if (++snapshots % static_cast<uint64_t>(opt.conglomerate_every) == 0) health.count("merges", tree.conglomerate());
      health.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      health.set("leaves", tree.leafCount());
      health.set("memory_bytes", tree.memoryBytes());
    });
  }

  bool hasChanges() const {
    if (acked_version == 0) return true;
    return (acked_version >> 32) != incarnation || (acked_version & 0xffffffffu) < tree.version();
  }

  void offer() {
    if (!opt.send_deltas) return;
    const auto now = std::chrono::steady_clock::now();
    if (lock == Lock::kRequested || lock == Lock::kAwaitAck) {
      if (now - lock_since > std::chrono::milliseconds(static_cast<int64_t>(opt.lock_timeout_s * 1000))) {
        ctx.log.warn(lock == Lock::kRequested ? "lock not granted in time; retrying" : "delta not acknowledged; retrying");
        health.count("lock_timeouts");
        if (lock == Lock::kAwaitAck) release();
        lock = Lock::kIdle;
      }
      return;
    }
    if (lock != Lock::kIdle || !hasChanges()) return;
    helimap_msg_LockRequest r{};
    r.requester_id = ctx.vehicle_id;
    r.request_id = ++request_id;
    r.lease_ns = static_cast<int64_t>(opt.lease_s * 1e9);
    req_writer->write(r);
    lock = Lock::kRequested;
    lock_since = now;
    health.count("lock_requests");
  }

  void sendDelta() {
    std::vector<helimap_msg_MapBox> leaves;
    const bool full = acked_version == 0 || (acked_version >> 32) != incarnation;
    const uint32_t since = full ? 0 : static_cast<uint32_t>(acked_version & 0xffffffffu);
    tree.changedSince(since, [&](const core::Leaf& l) {
      helimap_msg_MapBox b{};
      for (int i = 0; i < 3; ++i) {
        b.lo_m[i] = static_cast<float>(l.box.lo[i]);
        b.hi_m[i] = static_cast<float>(l.box.hi[i]);
      }
      b.value = l.value;
      leaves.push_back(b);
    });
    helimap_msg_MapDelta d{};
    d.vehicle_id = ctx.vehicle_id;
    d.seq = inflight_seq = (incarnation << 32) | ++seq;
    d.fencing_token = token;
    d.base_version = full ? 0 : acked_version;
    d.version = inflight_version = fullVersion();
    // the age of the oldest change it carries: the merger measures snapshot -> shared map
    d.stamp_ns = oldest_unsent_ns >= 0 ? oldest_unsent_ns : runtime::missionNowNs();
    oldest_unsent_ns = -1;
    dds::borrow(d.leaves, leaves);
    delta_writer->write(d);
    health.count("deltas_sent");
    health.count("leaves_sent", leaves.size());
    lock = Lock::kAwaitAck;
    lock_since = std::chrono::steady_clock::now();
  }

  void release() {
    helimap_msg_LockRelease r{};
    r.requester_id = ctx.vehicle_id;
    r.token = token;
    rel_writer->write(r);
  }

  void onGrant() {
    grant_reader->take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
      if (g.requester_id != ctx.vehicle_id) return;
      if (g.status == helimap_msg_LOCK_GRANTED && lock == Lock::kRequested && g.request_id == request_id) {
        token = g.token;
        lock = Lock::kHeld;
        health.count("lock_grants");
        health.count("lock_wait_ms", static_cast<uint64_t>(std::chrono::duration<double, std::milli>(
                                                               std::chrono::steady_clock::now() - lock_since).count()));
        sendDelta();
      } else if (g.status == helimap_msg_LOCK_EXPIRED && g.token == token && lock != Lock::kIdle) {
        ctx.log.warn("lease " + std::to_string(token) + " expired before the delta was acknowledged");
        health.count("lease_expired");
        lock = Lock::kIdle;
      }
    });
  }

  void onAck() {
    ack_reader->take([&](const helimap_msg_DeltaAck& a, const dds_sample_info_t&) {
      if (a.vehicle_id != ctx.vehicle_id || a.seq != inflight_seq) return;
      switch (a.result) {
        case helimap_msg_DELTA_APPLIED:
          acked_version = inflight_version;
          health.count("deltas_applied");
          break;
        case helimap_msg_DELTA_DUPLICATE:
          if ((a.applied_version >> 32) == incarnation) acked_version = a.applied_version;
          health.count("deltas_duplicate");
          break;
        case helimap_msg_DELTA_GAP:
          acked_version = (a.applied_version >> 32) == incarnation ? a.applied_version : 0;
          health.count("deltas_gap");
          break;
        case helimap_msg_DELTA_STALE_TOKEN:
          ctx.log.warn("delta rejected: stale fencing token " + std::to_string(a.fencing_token));
          health.count("deltas_stale_token");
          break;
        default:
          health.count("deltas_invalid");
      }
      release();
      lock = Lock::kIdle;
    });
  }
};

GlobalMapper::GlobalMapper(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), impl_(std::make_unique<Impl>(ctx_, health_, std::move(o))) {}
GlobalMapper::~GlobalMapper() = default;

void GlobalMapper::configure(dds::Executor& exec) {
  auto& im = *impl_;
  auto& p = ctx_.participant;
  im.path = im.opt.map_file.empty() ? im.opt.state_dir + "/vehicle" + std::to_string(ctx_.vehicle_id) + ".hmap" : im.opt.map_file;
  im.load();
  im.snap_reader = std::make_unique<dds::Subscription<helimap_msg_LocalMapSnapshot>>(p, dds::topics::kLocalMap, dds::profiles::snapshot(), dds::profiles::snapshot());
  const auto all = dds::profiles::delta();
  im.delta_writer = std::make_unique<dds::Publication<helimap_msg_MapDelta>>(p, dds::topics::kMapDelta, all);
  im.ack_reader = std::make_unique<dds::Subscription<helimap_msg_DeltaAck>>(p, dds::topics::kDeltaAck, all);
  const auto lockq = dds::profiles::lock();
  im.req_writer = std::make_unique<dds::Publication<helimap_msg_LockRequest>>(p, dds::topics::kLockRequest, lockq);
  im.grant_reader = std::make_unique<dds::Subscription<helimap_msg_LockGrant>>(p, dds::topics::kLockGrant, lockq);
  im.rel_writer = std::make_unique<dds::Publication<helimap_msg_LockRelease>>(p, dds::topics::kLockRelease, lockq);
  const auto statq = dds::profiles::stats();
  im.stats_writer = std::make_unique<dds::Publication<helimap_msg_MapStats>>(p, dds::topics::kMapStats, statq);

  im.exec = &exec;
  exec.add(*im.snap_reader, {[this] { impl_->onSnapshot(); }, nullptr, nullptr});
  exec.add(*im.grant_reader, {[this] { impl_->onGrant(); }, nullptr, nullptr});
  exec.add(*im.ack_reader, {[this] { impl_->onAck(); }, nullptr, nullptr});
  exec.every(std::chrono::milliseconds(static_cast<int64_t>(im.opt.delta_period_s * 1000)), [this] { impl_->offer(); });
  exec.every(std::chrono::milliseconds(200), [this] {
    auto& i = *impl_;
    if (i.dirty && std::chrono::steady_clock::now() - i.last_save >
                       std::chrono::milliseconds(static_cast<int64_t>(i.opt.save_interval_s * 1000))) {
      try {
        i.save();
      } catch (const std::exception& e) {
        ctx_.log.throttled(runtime::LogLevel::kError, "save", std::string("save failed: ") + e.what());
        health_.count("save_failures");
      }
    }
  });
  exec.every(std::chrono::seconds(1), [this] {
    auto& i = *impl_;
    helimap_msg_MapStats s{};
    s.map_id = ctx_.vehicle_id;
    s.version = i.fullVersion();
    s.stamp_ns = runtime::missionNowNs();
    s.leaves = i.tree.leafCount();
    s.nodes = i.tree.nodeCount();
    s.memory_bytes = i.tree.memoryBytes();
    i.stats_writer->write(s);
  });
}

void GlobalMapper::deactivate() {
  auto& i = *impl_;
  i.onSnapshot();  // what is still queued
  i.tree.conglomerate();
  if (i.opt.send_deltas && i.exec && i.opt.final_flush_s > 0) {
    // the last changes reach the merger before we go (a clean stop loses nothing)
    const bool done = i.exec->spinUntil(
        [&] {
          if (i.lock == Impl::Lock::kIdle && i.hasChanges()) i.offer();
          return i.lock == Impl::Lock::kIdle && !i.hasChanges();
        },
        std::chrono::milliseconds(static_cast<int64_t>(i.opt.final_flush_s * 1000)));
    ctx_.log.info(done ? "final delta acknowledged" : "final delta not acknowledged in time");
  }
  try {
    i.save();
    ctx_.log.info("saved " + i.path + ": " + std::to_string(i.tree.leafCount()) + " leaves");
  } catch (const std::exception& e) {
    ctx_.log.error(std::string("final save failed: ") + e.what());
  }
}

}  // namespace helimap::global_mapper

#include "helimap/live/live.hpp"

#include "helimap/core/input_checks.hpp"
#include "helimap/core/link_budget.hpp"
#include "helimap/core/map_codec.hpp"

#include <unistd.h>

#include <map>
#include <random>

namespace helimap::live {

namespace {

using Clock = std::chrono::steady_clock;

// May the writer of this reply serve map `map_id`? The site's processes (the merger, replicas)
// any map; vehicle N's only its own window, map N (a vehicle's identity may write replies, for
// its window: without this it could answer for the shared map); the default partition only
// while this side is unsecured (plain DDS tools, tests).
template <class R>
bool mayServe(const R& reader, const dds_sample_info_t& info, uint32_t map_id, bool secure) {
  return dds::writerIsSite(reader, info, secure) || dds::writerMayClaim(reader, info, map_id, secure);
}

}  // namespace

helimap_msg_MapBox wireBox(const core::Box& b, int32_t v) {
  helimap_msg_MapBox m{};
  for (int i = 0; i < 3; ++i) {
    m.lo_m[i] = static_cast<float>(b.lo[i]);
    m.hi_m[i] = static_cast<float>(b.hi[i]);
  }
  m.value = v;
  return m;
}

core::Box coreBox(const helimap_msg_MapBox& m) {
  return {core::Vec3(m.lo_m[0], m.lo_m[1], m.lo_m[2]), core::Vec3(m.hi_m[0], m.hi_m[1], m.hi_m[2])};
}

uint64_t newClientId() {
  std::random_device rd;
  const uint64_t a = (static_cast<uint64_t>(rd()) << 32) ^ rd();
  const uint64_t t = static_cast<uint64_t>(Clock::now().time_since_epoch().count());
  const uint64_t id = a ^ (t * 0x9E3779B97F4A7C15ull) ^ (static_cast<uint64_t>(::getpid()) << 17);
  return id ? id : 1;
}

std::string checkScanBatch(const helimap_msg_ScanBatch& b, uint32_t& max_slot) {
  max_slot = 0;
  for (const auto& s : dds::view<helimap_msg_ScanSample>(b.samples)) max_slot = std::max(max_slot, s.slot);
  return core::checkScanHeader(b.min_range_m, b.max_range_m, b.first_stamp_ns, b.sample_period_ns, b.samples._length,
                               max_slot, b.mount.offset_body_m, b.mount.rpy_rad, core::ScanLimits{});
}

std::optional<RouteIn> routeFromWire(const helimap_msg_Route& r) {
  RouteIn out{r.vehicle_id, r.seq, r.start_stamp_ns, r.speed_mps, r.hover_s, {}};
  // bounded: a route is a planner's few dozen waypoints, flown from a mission time
  if (r.waypoints._length > 10000 || r.start_stamp_ns < 0 || r.start_stamp_ns > (int64_t(1) << 62)) return std::nullopt;
  for (const auto& p : dds::view<helimap_msg_PathPoint>(r.waypoints)) {
    const core::Vec3 v(p.ned_m[0], p.ned_m[1], p.ned_m[2]);
    if (!v.allFinite() || v.cwiseAbs().maxCoeff() > 1e5) return std::nullopt;
    out.waypoints.push_back(v);
  }
  if (out.waypoints.empty() || !(r.speed_mps > 0 && r.speed_mps < 50) || !(r.hover_s >= 0 && r.hover_s < 86400))
    return std::nullopt;
  return out;
}

core::QueryRequest fromWire(const helimap_msg_MapQueryRequest& m) {
  core::QueryRequest r;
  r.kind = static_cast<core::QueryKind>(m.kind);
  r.point = core::Vec3(m.point[0], m.point[1], m.point[2]);
  r.point2 = core::Vec3(m.point2[0], m.point2[1], m.point2[2]);
  r.range_m = m.range_m;
  r.clearance_m = m.clearance_m;
  r.unknown_is_free = m.unknown_is_free;
  return r;
}

void toWire(const core::QueryRequest& r, helimap_msg_MapQueryRequest& m) {
  m.kind = static_cast<uint8_t>(r.kind);
  for (int i = 0; i < 3; ++i) {
    m.point[i] = r.point[i];
    m.point2[i] = r.point2[i];
  }
  m.range_m = r.range_m;
  m.clearance_m = r.clearance_m;
  m.unknown_is_free = r.unknown_is_free;
}

// ---- query client ----------------------------------------------------------

struct QueryClient::Impl {
  dds::Publication<helimap_msg_MapQueryRequest> req;
  dds::Subscription<helimap_msg_MapQueryReply> rep;
  dds_entity_t waitset, cond;
  Impl(const dds::Participant& p)
      : req(p, dds::topics::kQueryRequest, dds::profiles::service()),
        rep(p, dds::topics::kQueryReply, dds::profiles::service()) {
    waitset = dds_create_waitset(p.handle());
    cond = dds_create_readcondition(rep.handle(), DDS_ANY_STATE);
    dds_waitset_attach(waitset, cond, 0);
  }
  ~Impl() {
    dds_delete(cond);
    dds_delete(waitset);
  }
};

QueryClient::QueryClient(const dds::Participant& p)
    : impl_(std::make_unique<Impl>(p)), id_(newClientId()), secure_(p.secure()) {}
QueryClient::~QueryClient() = default;

bool QueryClient::waitForServer(std::chrono::milliseconds timeout) {
  return dds::waitFor([&] { return impl_->req.matchedReaders() > 0 && impl_->rep.matchedWriters() > 0; }, timeout);
}

CallResult QueryClient::call(uint32_t map_id, const core::QueryRequest& r, std::chrono::milliseconds timeout) {
  const auto t0 = Clock::now();
  helimap_msg_MapQueryRequest m{};
  m.client_id = id_;
  m.request_id = ++next_request_;
  m.map_id = map_id;
  toWire(r, m);
  impl_->req.write(m);
  CallResult out;
  const auto end = t0 + timeout;
  // A server that has not discovered this client yet drops the request or its
  // reply (volatile topics): ask again, 50 ms after, then doubling. Queries are
  // reads; a second answer to the same request_id is discarded.
  auto resend_at = t0 + std::chrono::milliseconds(50);
  auto resend_gap = std::chrono::milliseconds(100);
  bool got = false;
  while (!got) {
    impl_->rep.take([&](const helimap_msg_MapQueryReply& a, const dds_sample_info_t& info) {
      if (got || a.client_id != id_ || a.request_id != m.request_id) return;  // another client's, or a late one
      if (a.map_id != map_id || !mayServe(impl_->rep, info, map_id, secure_)) {
        ++foreign_replies_;  // an answer for this map from a writer that may not serve it: not the answer
        return;
      }
      got = true;
      auto& q = out.answer;
      q.error = static_cast<core::QueryError>(a.error);
      q.error_text = a.error_text ? a.error_text : "";
      q.found = a.found;
      q.value = a.value;
      q.cell = coreBox(a.cell);
      q.distance_m = a.distance_m;
      q.occupied = a.occupied;
      q.free = a.free;
      q.unknown = a.unknown;
      q.occupied_volume_m3 = a.occupied_volume_m3;
      for (const auto& w : dds::view<helimap_msg_PathPoint>(a.path))
        q.path.emplace_back(w.ned_m[0], w.ned_m[1], w.ned_m[2]);
      out.map_version = a.map_version;
    });
    if (got) break;
    const auto now = Clock::now();
    if (now >= end) break;
    if (now >= resend_at) {
      impl_->req.write(m);
      ++resends_;
      resend_at = now + resend_gap;
      resend_gap = std::min(resend_gap * 2, std::chrono::milliseconds(800));
    }
    dds_waitset_wait(impl_->waitset, nullptr, 0,
                     std::chrono::duration_cast<std::chrono::nanoseconds>(std::min(end, resend_at) - now).count());
  }
  out.latency = Clock::now() - t0;
  if (!got) {
    out.timed_out = true;
    out.answer.error = core::QueryError::kNotReady;
    out.answer.error_text = "no answer from map " + std::to_string(map_id) + " within " +
                            std::to_string(timeout.count()) + " ms (is its server running?)";
  }
  return out;
}

// ---- query server ----------------------------------------------------------

struct QueryServer::Impl {
  dds::Subscription<helimap_msg_MapQueryRequest> req;
  dds::Publication<helimap_msg_MapQueryReply> rep;
  // per peer (participant): microseconds of answering it may still use (QueryBudget)
  std::map<dds_instance_handle_t, core::TokenBucket> budget;
  Impl(const dds::Participant& p)
      : req(p, dds::topics::kQueryRequest, dds::profiles::service()),
        rep(p, dds::topics::kQueryReply, dds::profiles::service()) {}
};

QueryServer::QueryServer(const dds::Participant& p, dds::Executor& exec, uint32_t map_id, AnswerFn answer,
                         VersionFn version, const QueryBudget& budget)
    : impl_(std::make_unique<Impl>(p)),
      map_id_(map_id),
      answer_(std::move(answer)),
      version_(std::move(version)),
      budget_(budget) {
  exec.add(impl_->req, {[this] { onRequest(); }, nullptr, nullptr});
}
QueryServer::~QueryServer() = default;

void QueryServer::onRequest() {
  impl_->req.take([&](const helimap_msg_MapQueryRequest& m, const dds_sample_info_t& info) {
    if (m.map_id != map_id_) return;  // another server's
    if (serving_ && !serving_()) return;
    ++counters_.requests;
    core::TokenBucket* bucket = nullptr;
    if (budget_.cpu_share > 0) {
      // a writer not matched (any more) is its own peer
      const dds_instance_handle_t peer = impl_->req.writerParticipant(info).value_or(info.publication_handle);
      if (impl_->budget.size() >= 4096 && !impl_->budget.count(peer)) impl_->budget.erase(impl_->budget.begin());
      bucket = &impl_->budget.try_emplace(peer, budget_.cpu_share * 1e6, budget_.burst_s).first->second;
      bucket->refill(std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count());
    }
    core::QueryAnswer a;
    if (bucket != nullptr && bucket->tokens() <= 0) {
      ++counters_.rate_limited;
      a.error = core::QueryError::kBusy;
      a.error_text = "busy: this peer has used its share of the server (" +
                     std::to_string(static_cast<int>(budget_.cpu_share * 100 + 0.5)) + " % of a core); ask again later";
    } else {
      const auto t0 = Clock::now();
      a = answer_(fromWire(m));
      if (bucket != nullptr)
        bucket->take(
            std::max(budget_.min_cost_us, std::chrono::duration<double, std::micro>(Clock::now() - t0).count()));
      if (a.error != core::QueryError::kOk) ++counters_.errors;
    }
    helimap_msg_MapQueryReply r{};
    r.client_id = m.client_id;
    r.request_id = m.request_id;
    r.map_id = map_id_;
    r.kind = m.kind;
    r.error = static_cast<int32_t>(a.error);
    r.error_text = const_cast<char*>(a.error_text.c_str());
    r.map_version = version_ ? version_() : 0;
    r.found = a.found;
    r.value = a.value;
    r.cell = wireBox(a.cell, a.value);
    r.distance_m = a.distance_m;
    r.occupied = a.occupied;
    r.free = a.free;
    r.unknown = a.unknown;
    r.occupied_volume_m3 = a.occupied_volume_m3;
    std::vector<helimap_msg_PathPoint> path;
    for (const auto& p : a.path) path.push_back({{p.x(), p.y(), p.z()}});
    dds::borrow(r.path, path);
    impl_->rep.write(r);
  });
}

// ---- snapshot server -------------------------------------------------------

struct SnapshotServer::Impl {
  dds::Subscription<helimap_msg_MapSnapshotRequest> req;
  dds::Publication<helimap_msg_MapSnapshotChunk> rep;
  // per requesting writer: when it was last served (a peer may not have the map encoded for it
  // over and over; a client id is the client's own word, its writer is not)
  std::map<dds_instance_handle_t, std::chrono::steady_clock::time_point> served;
  Impl(const dds::Participant& p)
      : req(p, dds::topics::kSnapshotRequest, dds::profiles::service()),
        rep(p, dds::topics::kSnapshotReply, dds::profiles::service()) {}
};

SnapshotServer::SnapshotServer(const dds::Participant& p, dds::Executor& exec, uint32_t map_id, EncodeFn encode,
                               size_t chunk_bytes)
    : impl_(std::make_unique<Impl>(p)), map_id_(map_id), encode_(std::move(encode)), chunk_bytes_(chunk_bytes) {
  exec.add(impl_->req, {[this] { onRequest(); }, nullptr, nullptr});
}
SnapshotServer::~SnapshotServer() = default;

void SnapshotServer::onRequest() {
  impl_->req.take([&](const helimap_msg_MapSnapshotRequest& m, const dds_sample_info_t& info) {
    if (m.map_id != map_id_) return;
    if (serving_ && !serving_()) return;
    ++counters_.requests;
    // at most one snapshot per writer every kMinSnapshotInterval: more are dropped (the client asks again)
    const auto now = std::chrono::steady_clock::now();
    auto& last = impl_->served[info.publication_handle];
    if (last.time_since_epoch().count() != 0 && now - last < kMinSnapshotInterval) {
      ++counters_.rate_limited;
      return;
    }
    last = now;
    if (impl_->served.size() > 4096) impl_->served.clear();
    const auto [bytes, version] = encode_();
    const size_t max = m.max_chunk_bytes ? std::clamp<size_t>(m.max_chunk_bytes, 1024, 8 << 20) : chunk_bytes_;
    const auto chunks = core::chunkBytes(bytes, max);
    const uint32_t crc = core::crc32(bytes);
    for (size_t i = 0; i < chunks.size(); ++i) {
      helimap_msg_MapSnapshotChunk c{};
      c.client_id = m.client_id;
      c.request_id = m.request_id;
      c.map_id = map_id_;
      c.version = version;
      c.chunk_index = static_cast<uint32_t>(i);
      c.chunk_count = static_cast<uint32_t>(chunks.size());
      c.total_bytes = bytes.size();
      c.crc32 = crc;
      c.error = 0;
      c.error_text = const_cast<char*>("");
      c.data._buffer = const_cast<uint8_t*>(chunks[i].data());
      c.data._length = c.data._maximum = static_cast<uint32_t>(chunks[i].size());
      c.data._release = false;
      impl_->rep.write(c);
    }
  });
}

// ---- replica client --------------------------------------------------------

struct ReplicaClient::Impl {
  dds::Subscription<helimap_msg_SharedMapDelta> deltas;
  dds::Publication<helimap_msg_MapSnapshotRequest> req;
  dds::Subscription<helimap_msg_MapSnapshotChunk> chunks;
  Impl(const dds::Participant& p)
      : deltas(p, dds::topics::kSharedMapDelta, dds::profiles::sharedDelta()),
        req(p, dds::topics::kSnapshotRequest, dds::profiles::service()),
        chunks(p, dds::topics::kSnapshotReply, dds::profiles::service()) {}
};

ReplicaClient::ReplicaClient(const dds::Participant& p, dds::Executor& exec, const ReplicaOptions& o)
    : impl_(std::make_unique<Impl>(p)), opt_(o), participant_secure_(p.secure()), client_id_(newClientId()) {
  exec.add(impl_->deltas, {[this] { onDelta(); }, nullptr, nullptr});
  exec.add(impl_->chunks, {[this] { onChunk(); }, nullptr, nullptr});
  exec.every(
      std::chrono::milliseconds(100), [this] { tick(); }, std::chrono::milliseconds(50));
}
ReplicaClient::~ReplicaClient() = default;

void ReplicaClient::requestSnapshot() {
  if (impl_->req.matchedReaders() == 0) return;  // no server yet: tick() asks again
  helimap_msg_MapSnapshotRequest r{};
  r.client_id = client_id_;
  r.request_id = ++request_id_;
  r.map_id = opt_.map_id;
  r.max_chunk_bytes = opt_.max_chunk_bytes;
  impl_->req.write(r);
  ++counters_.snapshot_requests;
  waiting_ = true;
  requested_at_ = Clock::now();
}

void ReplicaClient::tick() {
  if (!replica_.ready() && (!waiting_ || Clock::now() - requested_at_ > opt_.snapshot_timeout)) requestSnapshot();
}

void ReplicaClient::onDelta() {
  std::vector<core::DeltaLeaf> leaves;
  bool changed = false;
  impl_->deltas.take([&](const helimap_msg_SharedMapDelta& d, const dds_sample_info_t& info) {
    if (d.map_id != opt_.map_id) return;
    ++counters_.deltas;
    // only the site writes the shared map's deltas (a secured vehicle cannot: its permissions; an
    // unsecured peer in the default partition only when this replica is unsecured too)
    if (!dds::writerIsSite(impl_->deltas, info, participant_secure_)) {
      ++counters_.foreign_deltas;
      return;
    }
    if (!core::checkSharedVersions(d.base_version, d.version).empty()) {
      ++counters_.bad_deltas;
      return;
    }
    leaves.clear();
    for (const auto& b : dds::view<helimap_msg_MapBox>(d.leaves)) leaves.push_back({coreBox(b), b.value});
    // the same limits as the merger's (only the merger may write here, but a copy is not trusted blindly):
    // a bad delta is dropped whole, and the next one's gap brings a snapshot
    for (size_t i = 0; i < leaves.size(); ++i)
      if (!core::checkLeaf(leaves[i].box, leaves[i].value, core::DeltaLimits{}, i).empty()) {
        ++counters_.bad_deltas;
        return;
      }
    const auto r = replica_.apply(d.base_version, d.version, leaves);
    if (r == core::ReplicaResult::kApplied) {
      changed = true;
      last_source_stamp_ns_ = d.source_stamp_ns;
      if (on_applied_) on_applied_(leaves);
    }
    if (r == core::ReplicaResult::kGap) {
      // missed samples or a new epoch: start over from a snapshot, keeping what follows
      ++counters_.resyncs;
      replica_.invalidate();
      replica_.apply(d.base_version, d.version, leaves);  // kept for after the snapshot
      requestSnapshot();
    }
  });
  if (changed && on_change_) on_change_();
}

void ReplicaClient::onChunk() {
  bool loaded = false;
  impl_->chunks.take([&](const helimap_msg_MapSnapshotChunk& c, const dds_sample_info_t& info) {
    if (c.client_id != client_id_ || c.request_id != request_id_ || c.error != 0) return;
    if (c.map_id != opt_.map_id || !mayServe(impl_->chunks, info, opt_.map_id, participant_secure_)) {
      ++counters_.foreign_chunks;  // a snapshot of this map from a writer that may not serve it
      return;
    }
    if (!assembler_.active() || c.chunk_index == 0)
      assembler_.start(c.request_id, c.chunk_count, c.total_bytes, c.crc32, c.version);
    assembler_.add(c.request_id, c.chunk_index, c.chunk_count, c.total_bytes, c.crc32, c.version,
                   dds::view<uint8_t>(c.data));
    if (!assembler_.complete()) return;
    const auto bytes = assembler_.take();
    waiting_ = false;
    if (!bytes) {
      ++counters_.bad_snapshots;
      return;  // tick() asks again
    }
    try {
      auto d = core::decodeMap(*bytes);
      const auto r = replica_.loadSnapshot(std::move(d.tree), c.version);
      ++counters_.snapshots_loaded;
      counters_.last_snapshot_bytes = bytes->size();
      counters_.last_snapshot_ms = std::chrono::duration<double, std::milli>(Clock::now() - requested_at_).count();
      loaded = true;
      if (r == core::ReplicaResult::kGap) {
        ++counters_.resyncs;
        replica_.invalidate();
      }
    } catch (const core::MapFormatError&) {
      ++counters_.bad_snapshots;
    }
  });
  if (loaded && on_snapshot_) on_snapshot_();
  if (loaded && on_change_) on_change_();
}

}  // namespace helimap::live

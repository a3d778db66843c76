// The live map over DDS: the thin adapters around core::MapReplica and
// core::answer (map_query.hpp). Used by the processes (the merger serves
// snapshots and shared-map queries, the local mapper local-window queries),
// by helimap-mapctl --live, and by users' planners.
//
//   QueryClient   call(map_id, request, timeout): one request/reply round trip
//   QueryServer   answers the requests addressed to one map id
//   SnapshotServer answers snapshot requests with the chunked encoding
//   ReplicaClient keeps a core::MapReplica from a snapshot + SharedMapDelta,
//                 resynchronising by itself on a gap
//
// Topics, QoS and the wire rules are in docs/live-map.md.
#pragma once

#include "helimap/core/delta_client.hpp"
#include "helimap/core/map_query.hpp"
#include "helimap/core/map_replica.hpp"
#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"

#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>

namespace helimap::live {

// A random id for this client (64 bits; collisions are negligible).
uint64_t newClientId();

// What a call returned: the answer (error kOk or the server's error), or a
// timeout (error kNotReady, "no answer ...").
struct CallResult {
  core::QueryAnswer answer;
  uint64_t map_version = 0;
  bool timed_out = false;
  std::chrono::nanoseconds latency{0};
};

class QueryClient {
 public:
  explicit QueryClient(const dds::Participant& p);
  ~QueryClient();
  // Waits until a server's request reader and reply writer have matched (up to timeout).
  bool waitForServer(std::chrono::milliseconds timeout);
  // One request to map `map_id` (0: the shared map; N: vehicle N's local window).
  CallResult call(uint32_t map_id, const core::QueryRequest& r, std::chrono::milliseconds timeout);
  [[nodiscard]] uint64_t clientId() const { return id_; }
  // Requests sent again because no answer came in time (see call()).
  [[nodiscard]] uint64_t resends() const { return resends_; }
  // Replies to this client's requests from writers that may not serve the map asked (a vehicle
  // answering for the shared map or another's window): dropped, the real server's awaited.
  [[nodiscard]] uint64_t foreignReplies() const { return foreign_replies_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  uint64_t id_;
  bool secure_ = false;
  uint64_t next_request_ = 0;
  uint64_t resends_ = 0;
  uint64_t foreign_replies_ = 0;
};

// Counters a server reports into its component's Diagnostics.
struct ServerCounters {
  uint64_t requests = 0, errors = 0, rate_limited = 0;
};

// What one peer (a participant: a process, however many clients it makes) may
// cost a query server: its answers' time is charged to a bucket that refills at
// cpu_share of a core and holds burst_s of it; a request that finds the bucket
// empty is answered MAP_ERROR_BUSY at once, without being looked at. Each
// request costs at least min_cost_us, so a flood of cheap ones is bounded too
// (at the default 25 000 a second). cpu_share 0: no limit.
struct QueryBudget {
  double cpu_share = 0.25;
  double burst_s = 0.5;
  double min_cost_us = 10;
};

class QueryServer {
 public:
  using AnswerFn = std::function<core::QueryAnswer(const core::QueryRequest&)>;
  using VersionFn = std::function<uint64_t()>;
  QueryServer(const dds::Participant& p, dds::Executor& exec, uint32_t map_id, AnswerFn answer, VersionFn version,
              const QueryBudget& budget = {});
  ~QueryServer();
  [[nodiscard]] const ServerCounters& counters() const { return counters_; }
  // Requests are answered only while serving() holds (a standby merger's are dropped).
  void setServing(std::function<bool()> serving) { serving_ = std::move(serving); }

 private:
  void onRequest();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  uint32_t map_id_;
  AnswerFn answer_;
  VersionFn version_;
  QueryBudget budget_;
  ServerCounters counters_;
  std::function<bool()> serving_;
};

// A peer (one DDS writer) is served at most one snapshot this often; requests
// in between are dropped and counted (its replica asks again).
inline constexpr std::chrono::milliseconds kMinSnapshotInterval{250};

class SnapshotServer {
 public:
  // encode(): the map's encoding and its version, taken when a request arrives.
  using EncodeFn = std::function<std::pair<std::vector<uint8_t>, uint64_t>()>;
  SnapshotServer(const dds::Participant& p, dds::Executor& exec, uint32_t map_id, EncodeFn encode,
                 size_t chunk_bytes = 256 * 1024);
  ~SnapshotServer();
  [[nodiscard]] const ServerCounters& counters() const { return counters_; }
  // Requests are answered only while serving() holds (a standby merger's are dropped).
  void setServing(std::function<bool()> serving) { serving_ = std::move(serving); }

 private:
  void onRequest();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  uint32_t map_id_;
  EncodeFn encode_;
  size_t chunk_bytes_;
  ServerCounters counters_;
  std::function<bool()> serving_;
};

struct ReplicaOptions {
  uint32_t map_id = 0;
  std::chrono::milliseconds snapshot_timeout{5000};  // ask again when a snapshot takes longer
  uint32_t max_chunk_bytes = 0;                      // 0: the server's default
};

struct ReplicaCounters {
  uint64_t snapshot_requests = 0, snapshots_loaded = 0, bad_snapshots = 0, deltas = 0, resyncs = 0;
  uint64_t bad_deltas = 0;           // dropped: a leaf outside core::DeltaLimits, versions out of order
  uint64_t foreign_deltas = 0;       // dropped: not written by the site
  uint64_t foreign_chunks = 0;       // dropped: a snapshot chunk from a writer that may not serve the map
  uint64_t last_snapshot_bytes = 0;  // the encoding of the last snapshot loaded
  double last_snapshot_ms = 0;       // request -> loaded (transfer, check, decode)
};

// Keeps an exact replica of a map on an executor (its handlers run there).
class ReplicaClient {
 public:
  ReplicaClient(const dds::Participant& p, dds::Executor& exec, const ReplicaOptions& o = {});
  ~ReplicaClient();
  [[nodiscard]] const core::MapReplica& replica() const { return replica_; }
  [[nodiscard]] bool ready() const { return replica_.ready(); }
  [[nodiscard]] const ReplicaCounters& counters() const { return counters_; }
  // Called after each change of the replica (snapshot loaded or delta applied).
  void onChange(std::function<void()> f) { on_change_ = std::move(f); }
  // Called with the leaves of each delta applied (not for snapshots).
  void onApplied(std::function<void(std::span<const core::DeltaLeaf>)> f) { on_applied_ = std::move(f); }
  // Called after a snapshot was loaded.
  void onSnapshot(std::function<void()> f) { on_snapshot_ = std::move(f); }
  // The source stamp (the oldest vehicle change, mission clock; 0 unknown) of
  // the delta being applied: valid inside onApplied.
  [[nodiscard]] int64_t lastSourceStampNs() const { return last_source_stamp_ns_; }

 private:
  void requestSnapshot();
  void onDelta();
  void onChunk();
  void tick();
  struct Impl;
  std::unique_ptr<Impl> impl_;
  ReplicaOptions opt_;
  bool participant_secure_ = false;
  core::MapReplica replica_;
  core::SnapshotAssembler assembler_;
  ReplicaCounters counters_;
  uint64_t client_id_, request_id_ = 0;
  std::chrono::steady_clock::time_point requested_at_{};
  bool waiting_ = false;
  int64_t last_source_stamp_ns_ = 0;
  std::function<void()> on_change_, on_snapshot_;
  std::function<void(std::span<const core::DeltaLeaf>)> on_applied_;
};

// A Route sample, checked: finite waypoints within 100 km, 0 < speed < 50 m/s,
// 0 <= hover < 1 day, at least one waypoint. nullopt when it fails any check.
struct RouteIn {
  uint32_t vehicle_id;
  uint64_t seq;
  int64_t start_stamp_ns;
  double speed_mps, hover_s;
  std::vector<core::Vec3> waypoints;
};
std::optional<RouteIn> routeFromWire(const helimap_msg_Route& r);

// A ScanBatch's header checked (core::checkScanHeader, with its samples' largest slot): "" when it
// passes, else "reason: what" (reason is the counter to reject under). max_slot: the largest slot.
std::string checkScanBatch(const helimap_msg_ScanBatch& b, uint32_t& max_slot);

// Conversions between the wire and the core (exposed for tests and tools).
core::QueryRequest fromWire(const helimap_msg_MapQueryRequest& m);
// A box with its value on the wire (float32 metres), and back: the one
// conversion every process uses for MapBox.
helimap_msg_MapBox wireBox(const core::Box& b, int32_t value);
core::Box coreBox(const helimap_msg_MapBox& m);
void toWire(const core::QueryRequest& r, helimap_msg_MapQueryRequest& m);

}  // namespace helimap::live

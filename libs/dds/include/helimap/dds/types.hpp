// TopicTraits for every generated helimap::msg type, and helpers to point DDS
// sequences at std::vector storage without copies (the writer does not free them).
#pragma once

#include "helimap.h"
#include "helimap/dds/dds.hpp"

#include <span>
#include <vector>

#define HELIMAP_DDS_TOPIC(T)                                                              \
  template <>                                                                             \
  struct TopicTraits<helimap_msg_##T> {                                                   \
    static const dds_topic_descriptor_t* descriptor() { return &helimap_msg_##T##_desc; } \
    static constexpr const char* kDefaultName = "helimap/" #T;                            \
  };

namespace helimap::dds {
HELIMAP_DDS_TOPIC(ScanBatch)
HELIMAP_DDS_TOPIC(NavState)
HELIMAP_DDS_TOPIC(LocalMapSnapshot)
HELIMAP_DDS_TOPIC(MapDelta)
HELIMAP_DDS_TOPIC(DeltaAck)
HELIMAP_DDS_TOPIC(LockRequest)
HELIMAP_DDS_TOPIC(LockGrant)
HELIMAP_DDS_TOPIC(LockRelease)
HELIMAP_DDS_TOPIC(SharedMapDelta)
HELIMAP_DDS_TOPIC(MapStats)
HELIMAP_DDS_TOPIC(Diagnostics)
HELIMAP_DDS_TOPIC(MapSnapshotRequest)
HELIMAP_DDS_TOPIC(MapSnapshotChunk)
HELIMAP_DDS_TOPIC(MapQueryRequest)
HELIMAP_DDS_TOPIC(MapQueryReply)
HELIMAP_DDS_TOPIC(Route)
HELIMAP_DDS_TOPIC(MapChangeEvent)
HELIMAP_DDS_TOPIC(MissionClock)
HELIMAP_DDS_TOPIC(MergerHeartbeat)
HELIMAP_DDS_TOPIC(MergerLog)
HELIMAP_DDS_TOPIC(MergerLogAck)
HELIMAP_DDS_TOPIC(MergerState)
HELIMAP_DDS_TOPIC(PositionFix)

// Points a generated sequence at a vector's storage (no copy, not released).
template <class Seq, class E>
void borrow(Seq& seq, std::vector<E>& v) {
  seq._buffer = v.data();
  seq._length = static_cast<uint32_t>(v.size());
  seq._maximum = static_cast<uint32_t>(v.size());
  seq._release = false;
}
template <class E, class Seq>
std::span<const E> view(const Seq& seq) {
  return {seq._buffer, seq._length};
}

// Topic names used by the components. Per-vehicle types are keyed by vehicle_id,
// so one topic carries every vehicle.
namespace topics {
inline constexpr const char* kScanBatch = "helimap/scan";
inline constexpr const char* kNavState = "helimap/nav";
inline constexpr const char* kLocalMap = "helimap/local_map";
inline constexpr const char* kMapDelta = "helimap/map_delta";
inline constexpr const char* kDeltaAck = "helimap/map_delta_ack";
inline constexpr const char* kLockRequest = "helimap/lock/request";
inline constexpr const char* kLockGrant = "helimap/lock/grant";
inline constexpr const char* kLockRelease = "helimap/lock/release";
inline constexpr const char* kSharedMapDelta = "helimap/shared_map_delta";
inline constexpr const char* kMapStats = "helimap/map_stats";
inline constexpr const char* kDiagnostics = "helimap/diagnostics";
inline constexpr const char* kSnapshotRequest = "helimap/map/snapshot/request";
inline constexpr const char* kSnapshotReply = "helimap/map/snapshot/reply";
inline constexpr const char* kQueryRequest = "helimap/map/query/request";
inline constexpr const char* kQueryReply = "helimap/map/query/reply";
inline constexpr const char* kRoute = "helimap/route";
inline constexpr const char* kMapChanges = "helimap/map/changes";
inline constexpr const char* kClock = "helimap/clock";
inline constexpr const char* kMergerHeartbeat = "helimap/merger/heartbeat";
inline constexpr const char* kMergerLog = "helimap/merger/log";
inline constexpr const char* kMergerLogAck = "helimap/merger/log_ack";
inline constexpr const char* kMergerState = "helimap/merger/state";
inline constexpr const char* kPositionFix = "helimap/position_fix";
}  // namespace topics

// The QoS of each topic, defined once so that its writers and readers agree
// (docs/architecture.md has the table and the reasons).
namespace profiles {
// ScanBatch: reliable keep-last 1024 (2 s of slack at one sample per batch), deadline 500 ms, liveliness 1 s.
inline Qos scan() {
  return Qos::sensorStream(std::chrono::milliseconds(500), std::chrono::milliseconds(1000), 1024);
}
// NavState: transient-local depth 1, liveliness 300 ms (writers add a 200 ms deadline).
inline Qos nav(int depth = 1) {
  return Qos::state(depth, std::chrono::milliseconds(300));
}
// LocalMapSnapshot: transient-local depth 64, max_blocking 2 s.
inline Qos snapshot() {
  return Qos::state(64, std::chrono::milliseconds(1000), std::chrono::milliseconds(2000));
}
// MapDelta and DeltaAck: reliable keep-all, max_blocking 5 s.
inline Qos delta() {
  return Qos::reliableAll(std::chrono::milliseconds(5000));
}
// LockRequest, LockGrant, LockRelease: reliable keep-all, max_blocking 200 ms.
inline Qos lock() {
  return Qos::reliableAll(std::chrono::milliseconds(200));
}
// MapStats: transient-local depth 1.
inline Qos stats() {
  return Qos::state(1, std::chrono::milliseconds(5000));
}
// SharedMapDelta: transient-local depth 4, max_blocking 2 s.
inline Qos sharedDelta() {
  return Qos::state(4, std::chrono::milliseconds(5000), std::chrono::milliseconds(2000));
}
// Snapshot and query requests and replies: reliable keep-all, volatile,
// max_blocking 2 s (a reply is never dropped for a slow reader).
inline Qos service() {
  return Qos::reliableAll(std::chrono::milliseconds(2000));
}
// Route: transient-local depth 1 (the latest route is state: a late or
// restarted nav source gets it at once).
inline Qos route() {
  return Qos::state(1, std::chrono::milliseconds(5000));
}
// PositionFix: reliable keep-last 8, volatile (a fix is news only while fresh: the nav
// source refuses an old one anyway).
inline Qos positionFix() {
  return Qos::reliableAll(std::chrono::milliseconds(100)).keepLast(8);
}
// MissionClock: transient-local depth 1 (a late reader gets the clock at once).
inline Qos clock() {
  return Qos::state(1, std::chrono::milliseconds(5000));
}
// MergerHeartbeat: reliable keep-last 1 per merger, volatile (a heartbeat is news only when fresh).
inline Qos mergerHeartbeat() {
  return Qos::reliableAll(std::chrono::milliseconds(100)).keepLast(1);
}
// MergerLog: reliable keep-last 1024, max_blocking 10 ms; MergerLogAck and MergerState
// (keyed by merger): keep-last 1. Never keep-all: a killed merger's reader stays matched
// until its participant lease ends (10 s), and a keep-all writer of entries and whole states
// fills its history for it and blocks the primary's executor (seen: 2 s, its authority
// lapsed). A standby that misses an entry sees the gap in the indices and asks for the state.
inline Qos mergerLog(int depth = 1024) {
  return Qos::reliableAll(std::chrono::milliseconds(10)).keepLast(depth);
}
}  // namespace profiles

}  // namespace helimap::dds

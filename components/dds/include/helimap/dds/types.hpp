// TopicTraits for every generated helimap::msg type, and helpers to point DDS
// sequences at std::vector storage without copies (the writer does not free them).
#pragma once

#include "helimap.h"
#include "helimap/dds/dds.hpp"

#include <span>
#include <vector>

#define HELIMAP_DDS_TOPIC(T)                                                     \
  template <>                                                                    \
  struct TopicTraits<helimap_msg_##T> {                                          \
    static const dds_topic_descriptor_t* descriptor() { return &helimap_msg_##T##_desc; } \
    static constexpr const char* kDefaultName = "helimap/" #T;                  \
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
}  // namespace topics

}  // namespace helimap::dds

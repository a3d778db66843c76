// Deterministic samples of every topic type, and field-by-field comparison,
// shared by helimap-test-probe (publisher) and the integration tests.
#pragma once

#include "helimap/dds/types.hpp"

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

namespace helimap::testing {

struct SampleStore {
  std::vector<helimap_msg_ScanSample> scan;
  std::vector<helimap_msg_MapBox> boxes;
  std::vector<helimap_msg_Counter> counters;
  std::vector<helimap_msg_VehicleContribution> contrib;
  std::vector<uint8_t> bytes;
  std::vector<helimap_msg_PathPoint> path;
  std::string s1 = "local_mapper", s2 = "all good", c1 = "bad_line", c2 = "no_pose";
};

inline helimap_msg_MapBox box(int i) {
  helimap_msg_MapBox b{};
  for (int k = 0; k < 3; ++k) {
    b.lo_m[k] = -10.5f + i + 0.5f * k;  // one cell of the merger's lattice (0.5 m cells)
    b.hi_m[k] = b.lo_m[k] + 0.5f;
  }
  b.value = -405 * (i % 3) + 847 * (i % 2);
  return b;
}

inline void fill(SampleStore& st, helimap_msg_ScanBatch& m, uint32_t vid) {
  st.scan.clear();
  for (int i = 0; i < 25; ++i) {
    helimap_msg_ScanSample s{};
    s.slot = static_cast<uint32_t>(i);
    s.azimuth_rad = -1.3f + 0.1f * i;
    s.elevation_rad = 0.01f * i;
    s.range_m = 3.5f + i;
    s.status = static_cast<uint8_t>(i % 2);
    s.angle_count = static_cast<uint16_t>(10 + i);
    s.range_count = static_cast<uint16_t>(300 + i);
    st.scan.push_back(s);
  }
  m = {};
  m.vehicle_id = vid;
  m.sensor_id = 2;
  m.seq = 77;
  m.first_stamp_ns = 123456789012LL;
  m.sample_period_ns = 2000000;
  m.rejected = 3;
  for (int k = 0; k < 3; ++k) {
    m.mount.offset_body_m[k] = 0.1f * (k + 1);
    m.mount.rpy_rad[k] = -0.01f * (k + 1);
  }
  m.min_range_m = 0.5f;
  m.max_range_m = 19.812f;
  dds::borrow(m.samples, st.scan);
}

inline void fill(SampleStore&, helimap_msg_NavState& m, uint32_t vid) {
  m = {};
  m.vehicle_id = vid;
  m.stamp_ns = 5000000000LL + vid;
  for (int k = 0; k < 3; ++k) {
    m.position_ned_m[k] = 10.0 * vid + 1.5 * k;
    m.rpy_rad[k] = 0.1 * (k + 1);
    m.velocity_ned_mps[k] = 0.5f * k;
  }
  m.position_sigma_m = 0.05f;
  m.quality = helimap_msg_NAV_QUALITY_DEGRADED;
  for (int k = 0; k < 3; ++k) m.fix_correction_ned_m[k] = 0.25 * (k + 1) - 0.1 * vid;
}

inline void fill(SampleStore& st, helimap_msg_LocalMapSnapshot& m, uint32_t vid) {
  st.boxes.clear();
  for (int i = 0; i < 40; ++i) st.boxes.push_back(box(i));
  m = {};
  m.vehicle_id = vid;
  m.seq = 9;
  m.stamp_ns = 42;
  m.kind = helimap_msg_SNAPSHOT_EVICTED;
  for (int k = 0; k < 3; ++k) {
    m.origin_ned_m[k] = -20.0 + k;
    m.dims[k] = static_cast<uint32_t>(80 - 20 * k);
  }
  m.cell_size_m = 0.5f;
  m.value_kind = 1;
  dds::borrow(m.boxes, st.boxes);
  m.oldest_sample_stamp_ns = 41;
}

inline void fill(SampleStore& st, helimap_msg_MapDelta& m, uint32_t vid) {
  st.boxes.clear();
  for (int i = 0; i < 17; ++i) st.boxes.push_back(box(i + 3));
  m = {};
  m.vehicle_id = vid;
  m.seq = (3ULL << 32) | 5;
  m.fencing_token = 12;
  m.base_version = (3ULL << 32) | 100;
  m.version = (3ULL << 32) | 140;
  m.stamp_ns = -7;
  dds::borrow(m.leaves, st.boxes);
  st.bytes = {0, 1, 127, 128, 255, 40};
  m.leaf_encoding = 1;
  m.packed_leaf_count = 17;
  dds::borrow(m.packed_leaves, st.bytes);
}

inline void fill(SampleStore&, helimap_msg_DeltaAck& m, uint32_t vid) {
  m = {};
  m.vehicle_id = vid;
  m.seq = 99;
  m.fencing_token = 13;
  m.result = helimap_msg_DELTA_STALE_TOKEN;
  m.applied_version = 1ULL << 40;
  m.shared_version = 4;
}

inline void fill(SampleStore&, helimap_msg_LockRequest& m, uint32_t vid) {
  m = {};
  m.requester_id = vid;
  m.request_id = 8;
  m.lease_ns = 3000000000LL;
  m.renew = true;
  m.token = 5;
}

inline void fill(SampleStore&, helimap_msg_LockGrant& m, uint32_t vid) {
  m = {};
  m.requester_id = vid;
  m.request_id = 8;
  m.status = helimap_msg_LOCK_QUEUED;
  m.token = 6;
  m.expiry_ns = 77777;
  m.lease_ns = 3000000000LL;
  m.queue_position = 2;
}

inline void fill(SampleStore&, helimap_msg_LockRelease& m, uint32_t vid) {
  m = {};
  m.requester_id = vid;
  m.token = 6;
}

inline void fill(SampleStore& st, helimap_msg_SharedMapDelta& m, uint32_t) {
  st.boxes.clear();
  for (int i = 0; i < 5; ++i) st.boxes.push_back(box(i + 30));
  m = {};
  m.version = 31;
  m.stamp_ns = 1;
  dds::borrow(m.leaves, st.boxes);
  m.base_version = 30;
  m.map_id = 0;
  m.source_stamp_ns = -1;
}

inline void fill(SampleStore& st, helimap_msg_MapStats& m, uint32_t vid) {
  st.contrib.clear();
  for (uint32_t i = 1; i <= 3; ++i) st.contrib.push_back({i, 10 * i, 100 * i, (1ULL << 32) + i});
  m = {};
  m.map_id = vid;
  m.version = 8;
  m.stamp_ns = 9;
  m.leaves = 1000;
  m.nodes = 1999;
  m.memory_bytes = 31984;
  m.lock_waits = 4;
  m.deltas_rejected = 1;
  dds::borrow(m.contributions, st.contrib);
}

inline void fill(SampleStore& st, helimap_msg_Diagnostics& m, uint32_t vid) {
  st.counters = {{st.c1.data(), 3}, {st.c2.data(), 4}};
  m = {};
  m.component = st.s1.data();
  m.vehicle_id = vid;
  m.stamp_ns = 11;
  m.level = 1;
  m.message = st.s2.data();
  m.samples_in = 500;
  m.samples_out = 480;
  m.processing_time_ms_mean = 0.25f;
  m.processing_time_ms_max = 1.5f;
  m.queue_depth = 2;
  dds::borrow(m.rejected, st.counters);
  dds::borrow(m.counters, st.counters);
}

inline void fill(SampleStore&, helimap_msg_MapSnapshotRequest& m, uint32_t vid) {
  m = {};
  m.client_id = 0xfedcba9876543210ULL;
  m.request_id = 3;
  m.map_id = vid;
  m.max_chunk_bytes = 65536;
}

inline void fill(SampleStore& st, helimap_msg_MapSnapshotChunk& m, uint32_t vid) {
  st.bytes = {'H', 'M', 0, 9, 255};
  m = {};
  m.client_id = 17;
  m.request_id = 4;
  m.map_id = vid;
  m.version = (2ULL << 32) | 7;
  m.chunk_index = 1;
  m.chunk_count = 3;
  m.total_bytes = 123456;
  m.crc32 = 0xdeadbeef;
  m.error = helimap_msg_MAP_ERROR_NOT_READY;
  m.error_text = st.s2.data();
  dds::borrow(m.data, st.bytes);
}

inline void fill(SampleStore&, helimap_msg_MapQueryRequest& m, uint32_t vid) {
  m = {};
  m.client_id = 18;
  m.request_id = 5;
  m.map_id = vid;
  m.kind = helimap_msg_QUERY_PATH;
  for (int k = 0; k < 3; ++k) {
    m.point[k] = -1.25 * (k + 1);
    m.point2[k] = 100.0 / 3.0 * (k + 1);
  }
  m.range_m = 50.5;
  m.clearance_m = 1.75;
  m.unknown_is_free = true;
}

inline void fill(SampleStore& st, helimap_msg_MapQueryReply& m, uint32_t vid) {
  st.path.clear();
  for (int i = 0; i < 4; ++i) st.path.push_back({{1.0 * i, -2.0 * i, 0.1 + i}});
  m = {};
  m.client_id = 19;
  m.request_id = 6;
  m.map_id = vid;
  m.kind = helimap_msg_QUERY_RAY;
  m.error = 0;
  m.error_text = st.s1.data();
  m.map_version = (5ULL << 32) | 9;
  m.found = true;
  m.value = -300;
  m.cell = box(4);
  m.distance_m = 12.125;
  m.occupied = 10;
  m.free = 20;
  m.unknown = 30;
  m.occupied_volume_m3 = 1.25;
  dds::borrow(m.path, st.path);
}

inline void fill(SampleStore&, helimap_msg_PositionFix& m, uint32_t vid) {
  m = {};
  m.vehicle_id = vid;
  m.seq = 9;
  m.stamp_ns = 6000000000LL + vid;
  m.status = helimap_msg_FIX_DEGENERATE;
  for (int k = 0; k < 3; ++k) m.offset_ned_m[k] = 0.5 * k - 1.25;
  for (int k = 0; k < 6; ++k) m.covariance_m2[k] = 0.01f * (k + 1);
  m.horizontal_sigma_m = 2.5f;
  m.inlier_ratio = 0.875f;
  m.points = 123;
  m.map_version = (uint64_t(3) << 32) | 41;
}

inline void fill(SampleStore& st, helimap_msg_Route& m, uint32_t vid) {
  st.path.clear();
  for (int i = 0; i < 3; ++i) st.path.push_back({{10.0 * i, 5.0, -30.0 - i}});
  m = {};
  m.vehicle_id = vid;
  m.seq = 2;
  m.stamp_ns = 1000;
  m.start_stamp_ns = 2000;
  m.speed_mps = 4.5;
  m.hover_s = 2.5;
  m.reason = helimap_msg_ROUTE_REPLANNED;
  m.map_version = 77;
  dds::borrow(m.waypoints, st.path);
}

inline void fill(SampleStore&, helimap_msg_MapChangeEvent& m, uint32_t vid) {
  m = {};
  m.vehicle_id = vid;
  m.seq = 4;
  m.stamp_ns = 5;
  m.kind = helimap_msg_CHANGE_VANISHED_OBSTACLE;
  m.cell = box(7);
  m.prior_value = 900;
}

inline void fill(SampleStore&, helimap_msg_MissionClock& m, uint32_t vid) {
  m = {};
  m.mission_ns = 12345678901LL + vid;
  m.epoch_realtime_ns = 1766250000000000000LL;
  m.speed = 10.0;
  m.stepped = 1;
  m.until_mission_ns = 30000000000LL + vid;
}

inline void fill(SampleStore&, helimap_msg_MergerHeartbeat& m, uint32_t vid) {
  m = {};
  m.merger_id = vid;
  m.term = 7;
  m.role = helimap_msg_MERGER_STANDBY;
  m.log_index = 123456789012ULL;
  m.need_state = true;
  m.stamp_ns = 5000000000LL + vid;
  m.starting = true;
  m.epoch = 3;
}
inline void fill(SampleStore& st, helimap_msg_MergerLog& m, uint32_t vid) {
  st.bytes = {1, 2, 0, 255, 77, 9};
  m = {};
  m.merger_id = vid;
  m.term = 4;
  m.index = 99;
  dds::borrow(m.entry, st.bytes);
}
inline void fill(SampleStore&, helimap_msg_MergerLogAck& m, uint32_t vid) {
  m = {};
  m.merger_id = vid;
  m.term = 4;
  m.index = 98;
}
inline void fill(SampleStore& st, helimap_msg_MergerState& m, uint32_t vid) {
  st.bytes = {'H', 'M', 'S', 0, 1};
  m = {};
  m.for_merger = vid + 1;
  m.merger_id = vid;
  m.term = 4;
  m.index = 97;
  dds::borrow(m.state, st.bytes);
}

// Field-by-field equality (no memcmp: loaned samples carry padding bytes).
#define EQ(f) (a.f == b.f)
#define EQ3(f) (a.f[0] == b.f[0] && a.f[1] == b.f[1] && a.f[2] == b.f[2])
inline bool equal(const helimap_msg_ScanSample& a, const helimap_msg_ScanSample& b) {
  return EQ(slot) && EQ(azimuth_rad) && EQ(elevation_rad) && EQ(range_m) && EQ(status) && EQ(angle_count) &&
         EQ(range_count);
}
inline bool equal(const helimap_msg_MapBox& a, const helimap_msg_MapBox& b) {
  return EQ3(lo_m) && EQ3(hi_m) && EQ(value);
}
inline bool equal(const helimap_msg_VehicleContribution& a, const helimap_msg_VehicleContribution& b) {
  return EQ(vehicle_id) && EQ(deltas_applied) && EQ(leaves_applied) && EQ(version);
}
inline bool equal(const uint8_t& a, const uint8_t& b) {
  return a == b;
}
inline bool equal(const helimap_msg_PathPoint& a, const helimap_msg_PathPoint& b) {
  return EQ3(ned_m);
}
inline bool equal(const helimap_msg_Counter& a, const helimap_msg_Counter& b) {
  return std::string(a.name) == b.name && EQ(value);
}
template <class Seq, class E>
bool sameSeq(const Seq& a, const std::vector<E>& b) {
  if (a._length != b.size()) return false;
  for (size_t i = 0; i < b.size(); ++i)
    if (!equal(a._buffer[i], b[i])) return false;
  return true;
}
inline bool equal(const helimap_msg_ScanBatch& a, const helimap_msg_ScanBatch& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(sensor_id) && EQ(seq) && EQ(first_stamp_ns) && EQ(sample_period_ns) && EQ(rejected) &&
         EQ3(mount.offset_body_m) && EQ3(mount.rpy_rad) && EQ(min_range_m) && EQ(max_range_m) &&
         sameSeq(a.samples, st.scan);
}
inline bool equal(const helimap_msg_NavState& a, const helimap_msg_NavState& b, const SampleStore&) {
  return EQ(vehicle_id) && EQ(stamp_ns) && EQ3(position_ned_m) && EQ3(rpy_rad) && EQ3(velocity_ned_mps) &&
         EQ(position_sigma_m) && EQ(quality) && EQ3(fix_correction_ned_m);
}
inline bool equal(const helimap_msg_LocalMapSnapshot& a, const helimap_msg_LocalMapSnapshot& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(seq) && EQ(stamp_ns) && EQ(kind) && EQ3(origin_ned_m) && EQ(cell_size_m) && EQ3(dims) &&
         EQ(value_kind) && sameSeq(a.boxes, st.boxes) && EQ(oldest_sample_stamp_ns);
}
inline bool equal(const helimap_msg_MapDelta& a, const helimap_msg_MapDelta& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(seq) && EQ(fencing_token) && EQ(base_version) && EQ(version) && EQ(stamp_ns) &&
         sameSeq(a.leaves, st.boxes) && EQ(leaf_encoding) && EQ(packed_leaf_count) &&
         sameSeq(a.packed_leaves, st.bytes);
}
inline bool equal(const helimap_msg_DeltaAck& a, const helimap_msg_DeltaAck& b, const SampleStore&) {
  return EQ(vehicle_id) && EQ(seq) && EQ(fencing_token) && EQ(result) && EQ(applied_version) && EQ(shared_version);
}
inline bool equal(const helimap_msg_LockRequest& a, const helimap_msg_LockRequest& b, const SampleStore&) {
  return EQ(requester_id) && EQ(request_id) && EQ(lease_ns) && EQ(renew) && EQ(token);
}
inline bool equal(const helimap_msg_LockGrant& a, const helimap_msg_LockGrant& b, const SampleStore&) {
  return EQ(requester_id) && EQ(request_id) && EQ(status) && EQ(token) && EQ(expiry_ns) && EQ(lease_ns) &&
         EQ(queue_position);
}
inline bool equal(const helimap_msg_LockRelease& a, const helimap_msg_LockRelease& b, const SampleStore&) {
  return EQ(requester_id) && EQ(token);
}
inline bool equal(const helimap_msg_SharedMapDelta& a, const helimap_msg_SharedMapDelta& b, const SampleStore& st) {
  return EQ(version) && EQ(stamp_ns) && sameSeq(a.leaves, st.boxes) && EQ(base_version) && EQ(map_id) &&
         EQ(source_stamp_ns);
}
inline bool equal(const helimap_msg_MapStats& a, const helimap_msg_MapStats& b, const SampleStore& st) {
  return EQ(map_id) && EQ(version) && EQ(stamp_ns) && EQ(leaves) && EQ(nodes) && EQ(memory_bytes) && EQ(lock_waits) &&
         EQ(deltas_rejected) && sameSeq(a.contributions, st.contrib);
}
inline bool equal(const helimap_msg_Diagnostics& a, const helimap_msg_Diagnostics& b, const SampleStore& st) {
  return std::string(a.component) == b.component && EQ(vehicle_id) && EQ(stamp_ns) && EQ(level) &&
         std::string(a.message) == b.message && EQ(samples_in) && EQ(samples_out) && EQ(processing_time_ms_mean) &&
         EQ(processing_time_ms_max) && EQ(queue_depth) && sameSeq(a.rejected, st.counters) &&
         sameSeq(a.counters, st.counters);
}
inline bool equal(const helimap_msg_MapSnapshotRequest& a, const helimap_msg_MapSnapshotRequest& b,
                  const SampleStore&) {
  return EQ(client_id) && EQ(request_id) && EQ(map_id) && EQ(max_chunk_bytes);
}
inline bool equal(const helimap_msg_MapSnapshotChunk& a, const helimap_msg_MapSnapshotChunk& b, const SampleStore& st) {
  return EQ(client_id) && EQ(request_id) && EQ(map_id) && EQ(version) && EQ(chunk_index) && EQ(chunk_count) &&
         EQ(total_bytes) && EQ(crc32) && EQ(error) && std::string(a.error_text) == b.error_text &&
         sameSeq(a.data, st.bytes);
}
inline bool equal(const helimap_msg_MapQueryRequest& a, const helimap_msg_MapQueryRequest& b, const SampleStore&) {
  return EQ(client_id) && EQ(request_id) && EQ(map_id) && EQ(kind) && EQ3(point) && EQ3(point2) && EQ(range_m) &&
         EQ(clearance_m) && EQ(unknown_is_free);
}
inline bool equal(const helimap_msg_MapQueryReply& a, const helimap_msg_MapQueryReply& b, const SampleStore& st) {
  return EQ(client_id) && EQ(request_id) && EQ(map_id) && EQ(kind) && EQ(error) &&
         std::string(a.error_text) == b.error_text && EQ(map_version) && EQ(found) && EQ(value) &&
         equal(a.cell, b.cell) && EQ(distance_m) && EQ(occupied) && EQ(free) && EQ(unknown) && EQ(occupied_volume_m3) &&
         sameSeq(a.path, st.path);
}
inline bool equal(const helimap_msg_PositionFix& a, const helimap_msg_PositionFix& b, const SampleStore&) {
  bool cov = true;
  for (int k = 0; k < 6; ++k) cov = cov && a.covariance_m2[k] == b.covariance_m2[k];
  return EQ(vehicle_id) && EQ(seq) && EQ(stamp_ns) && EQ(status) && EQ3(offset_ned_m) && cov &&
         EQ(horizontal_sigma_m) && EQ(inlier_ratio) && EQ(points) && EQ(map_version);
}
inline bool equal(const helimap_msg_Route& a, const helimap_msg_Route& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(seq) && EQ(stamp_ns) && EQ(start_stamp_ns) && EQ(speed_mps) && EQ(hover_s) &&
         EQ(reason) && EQ(map_version) && sameSeq(a.waypoints, st.path);
}
inline bool equal(const helimap_msg_MapChangeEvent& a, const helimap_msg_MapChangeEvent& b, const SampleStore&) {
  return EQ(vehicle_id) && EQ(seq) && EQ(stamp_ns) && EQ(kind) && equal(a.cell, b.cell) && EQ(prior_value);
}
inline bool equal(const helimap_msg_MissionClock& a, const helimap_msg_MissionClock& b, const SampleStore&) {
  return EQ(mission_ns) && EQ(epoch_realtime_ns) && EQ(speed) && EQ(stepped) && EQ(until_mission_ns);
}
inline bool equal(const helimap_msg_MergerHeartbeat& a, const helimap_msg_MergerHeartbeat& b, const SampleStore&) {
  return EQ(merger_id) && EQ(term) && EQ(role) && EQ(log_index) && EQ(need_state) && EQ(stamp_ns) && EQ(starting) &&
         EQ(epoch);
}
inline bool equal(const helimap_msg_MergerLog& a, const helimap_msg_MergerLog& b, const SampleStore& st) {
  return EQ(merger_id) && EQ(term) && EQ(index) && sameSeq(a.entry, st.bytes);
}
inline bool equal(const helimap_msg_MergerLogAck& a, const helimap_msg_MergerLogAck& b, const SampleStore&) {
  return EQ(merger_id) && EQ(term) && EQ(index);
}
inline bool equal(const helimap_msg_MergerState& a, const helimap_msg_MergerState& b, const SampleStore& st) {
  return EQ(for_merger) && EQ(merger_id) && EQ(term) && EQ(index) && sameSeq(a.state, st.bytes);
}
#undef EQ
#undef EQ3

}  // namespace helimap::testing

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
         EQ(position_sigma_m) && EQ(quality);
}
inline bool equal(const helimap_msg_LocalMapSnapshot& a, const helimap_msg_LocalMapSnapshot& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(seq) && EQ(stamp_ns) && EQ(kind) && EQ3(origin_ned_m) && EQ(cell_size_m) && EQ3(dims) &&
         EQ(value_kind) && sameSeq(a.boxes, st.boxes);
}
inline bool equal(const helimap_msg_MapDelta& a, const helimap_msg_MapDelta& b, const SampleStore& st) {
  return EQ(vehicle_id) && EQ(seq) && EQ(fencing_token) && EQ(base_version) && EQ(version) && EQ(stamp_ns) &&
         sameSeq(a.leaves, st.boxes);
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
  return EQ(version) && EQ(stamp_ns) && sameSeq(a.leaves, st.boxes);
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
#undef EQ
#undef EQ3

}  // namespace helimap::testing

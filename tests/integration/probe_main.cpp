// helimap-test-probe: a DDS peer for the integration tests.
//   all VEHICLE            publish a canonical sample of every topic type, every 100 ms
//   nav N COUNT LEASE_MS   publish COUNT NavState per vehicle 1..N (transient-local),
//                          then keep vehicle 1 alive at 20 Hz (liveliness lease LEASE_MS)
//   lock-holder V LEASE_MS take the merger's lock and never release it; after being
//                          stopped (SIGSTOP) past the lease, send a delta with the old
//                          token and print the merger's answer
//   delta V VALUE          the global mapper's protocol once: request the lock as vehicle V,
//                          send one delta (a 0.5 m box at the origin, VALUE), print
//                          "granted", "ack RESULT" or "no grant", release
//   raw-delta V            write a delta of vehicle V with no lock (a box of +-50 m, 3000)
//   write-grant            create a LockGrant writer ("refused: ..." when not allowed)
//   chunk-pub SIZE COUNT HZ  write COUNT MapSnapshotChunks of SIZE bytes at HZ (the
//                          merger's topic; each carries its send time), print "sent"
//   chunk-sub COUNT        take them; print the one-way latency p50/p99 and the rate
//   hostile V SECONDS      as vehicle V, for SECONDS: every topic a vehicle may write, with
//                          hostile content (NaN, Inf, 1e30, 10^6-element sequences, forged
//                          and future tokens, others' leases, versions going back, made-up
//                          vehicle ids); prints "hostile done N" with the samples written
// With HELIMAP_IDENTITY the probe's participant is secured; HELIMAP_PROBE_VEHICLE N > 0:
// it writes in vehicle N's partition, else the site's (without an identity either: the
// default partition, a plain DDS peer). "refused: WHAT" and exit 3 when its participant
// or an entity is not allowed.
#include "samples.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <optional>
#include <string>
#include <thread>
#include <vector>

using namespace helimap;
using namespace std::chrono_literals;

namespace {
dds_domainid_t domain() {
  const char* d = std::getenv("HELIMAP_DOMAIN");
  return d ? static_cast<dds_domainid_t>(std::atoi(d)) : 0;
}
template <class T>
using Pub = dds::Publication<T>;
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const std::string mode = argv[1];
  std::optional<dds::Participant> pp;
  try {
    const char* pv = std::getenv("HELIMAP_PROBE_VEHICLE");
    const uint32_t vehicle = pv ? static_cast<uint32_t>(std::atoi(pv)) : 0;
    const char* id = std::getenv("HELIMAP_IDENTITY");
    if (vehicle == 0 && (id == nullptr || *id == 0))
      pp.emplace(domain());  // a plain DDS peer: the default partition
    else
      pp.emplace(dds::processParticipant(domain(), vehicle));
  } catch (const std::exception& e) {
    std::printf("refused: %s\n", e.what());
    return 3;
  }
  dds::Participant& p = *pp;
  try {
    if (mode == "write-grant") {
      Pub<helimap_msg_LockGrant> g(p, dds::topics::kLockGrant, dds::profiles::lock());
      std::puts("allowed");
      return 0;
    }
    if (mode == "chunk-pub" && argc >= 5) {
      const size_t size = static_cast<size_t>(std::atol(argv[2]));
      const int count = std::atoi(argv[3]);
      const double hz = std::atof(argv[4]);
      Pub<helimap_msg_MapSnapshotChunk> w(p, dds::topics::kSnapshotReply, dds::Qos::reliableAll(5000ms));
      if (!w.waitForReaders(1, 15s)) {
        std::puts("no reader");
        return 4;
      }
      std::this_thread::sleep_for(500ms);
      std::vector<uint8_t> data(size, 0x5a);
      const auto t0 = std::chrono::steady_clock::now();
      for (int k = 0; k < count; ++k) {
        helimap_msg_MapSnapshotChunk c{};
        c.client_id = 1;
        c.request_id = static_cast<uint64_t>(k);
        c.chunk_count = static_cast<uint32_t>(count);
        c.version = static_cast<uint64_t>(dds::nowNs());
        c.error_text = const_cast<char*>("");
        dds::borrow(c.data, data);
        w.write(c);
        if (hz > 0) std::this_thread::sleep_until(t0 + std::chrono::duration<double>((k + 1) / hz));
      }
      std::puts("sent");
      std::fflush(stdout);
      std::this_thread::sleep_for(2s);
      return 0;
    }
    if (mode == "chunk-sub" && argc >= 3) {
      const int count = std::atoi(argv[2]);
      dds::Subscription<helimap_msg_MapSnapshotChunk> r(p, dds::topics::kSnapshotReply, dds::Qos::reliableAll(5000ms));
      std::puts("ready");
      std::fflush(stdout);
      std::vector<double> lat;
      size_t bytes = 0;
      int64_t first = 0, last = 0;
      // polled every 20 us: a waitFor's 5 ms would be the latency measured
      const auto until = std::chrono::steady_clock::now() + 120s;
      while (static_cast<int>(lat.size()) < count && std::chrono::steady_clock::now() < until) {
        const size_t n = r.take([&](const helimap_msg_MapSnapshotChunk& c, const dds_sample_info_t&) {
          const int64_t now = dds::nowNs();
          if (first == 0) first = now;
          last = now;
          lat.push_back((now - static_cast<int64_t>(c.version)) * 1e-3);
          bytes += c.data._length;
        });
        if (n == 0) std::this_thread::sleep_for(20us);
      }
      std::sort(lat.begin(), lat.end());
      const auto q = [&](double f) { return lat.empty() ? 0.0 : lat[static_cast<size_t>(f * (lat.size() - 1))]; };
      const double s_ = std::max(1e-9, (last - first) * 1e-9);
      std::printf("received %zu p50_us %.0f p99_us %.0f MBps %.1f\n", lat.size(), q(0.5), q(0.99), bytes / s_ / 1e6);
      return 0;
    }
    if (mode == "hostile" && argc >= 4) {
      const uint32_t v = static_cast<uint32_t>(std::atoi(argv[2]));
      const double seconds = std::atof(argv[3]);
      const float nanf = std::numeric_limits<float>::quiet_NaN(), inff = std::numeric_limits<float>::infinity();
      const double nan = std::numeric_limits<double>::quiet_NaN();
      Pub<helimap_msg_ScanBatch> scan(p, dds::topics::kScanBatch, dds::profiles::scan());
      Pub<helimap_msg_NavState> navw(p, dds::topics::kNavState, dds::profiles::nav());
      Pub<helimap_msg_LocalMapSnapshot> snap(p, dds::topics::kLocalMap, dds::profiles::snapshot());
      Pub<helimap_msg_MapDelta> delta(p, dds::topics::kMapDelta, dds::profiles::delta());
      Pub<helimap_msg_LockRequest> req(p, dds::topics::kLockRequest, dds::profiles::lock());
      Pub<helimap_msg_LockRelease> rel(p, dds::topics::kLockRelease, dds::profiles::lock());
      Pub<helimap_msg_Route> route(p, dds::topics::kRoute, dds::profiles::route());
      Pub<helimap_msg_MapQueryRequest> query(p, dds::topics::kQueryRequest, dds::profiles::service());
      Pub<helimap_msg_MapSnapshotRequest> sreq(p, dds::topics::kSnapshotRequest, dds::profiles::service());
      Pub<helimap_msg_Diagnostics> diagw(p, dds::topics::kDiagnostics, dds::Qos::diagnostics());
      Pub<helimap_msg_PositionFix> fixw(p, dds::topics::kPositionFix, dds::profiles::positionFix());
      std::this_thread::sleep_for(2s);  // matched (secured discovery takes a moment)
      std::puts("hostile ready");
      std::fflush(stdout);
      uint64_t n = 0;
      std::vector<helimap_msg_ScanSample> samples(100000);
      for (size_t i = 0; i < samples.size(); ++i) samples[i] = {uint32_t(i), nanf, inff, 1e30f, 0, 0, 0};
      std::vector<helimap_msg_MapBox> big(1000000, helimap_msg_MapBox{{0, 0, 0}, {0.5f, 0.5f, 0.5f}, INT32_MIN});
      std::vector<helimap_msg_MapBox> bad{{{nanf, 0, 0}, {1, 1, 1}, 5},
                                          {{-9.9e6f, -9.9e6f, -9.9e6f}, {9.9e6f, 9.9e6f, 9.9e6f}, 3000},
                                          {{1, 1, 1}, {0, 0, 0}, 7},
                                          {{0, 0, 0}, {1, 1, 1}, INT32_MIN}};
      std::vector<helimap_msg_PathPoint> wps{{{nan, 0, 0}}, {{1e30, 1e30, 1e30}}};
      const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
      for (uint64_t k = 0; std::chrono::steady_clock::now() < end; ++k) {
        const int variant = static_cast<int>(k % 4);
        helimap_msg_ScanBatch b{};
        b.vehicle_id = variant == 3 ? 424242 : v;
        b.seq = k;
        b.first_stamp_ns = variant == 0 ? INT64_MAX : (variant == 1 ? -5 : 1'000'000'000);
        b.sample_period_ns = variant == 2 ? INT64_MAX : 2'000'000;
        b.min_range_m = variant == 1 ? -1.f : 0.f;
        b.max_range_m = variant == 0 ? 1e30f : (variant == 2 ? nanf : 30.f);
        b.mount.offset_body_m[0] = variant == 3 ? nanf : 0.f;
        std::vector<helimap_msg_ScanSample> few(samples.begin(), samples.begin() + 10);
        if (k % 16 == 0)
          dds::borrow(b.samples, samples);
        else
          dds::borrow(b.samples, few);
        scan.write(b);
        helimap_msg_NavState m{};
        m.vehicle_id = variant == 3 ? 5000 + static_cast<uint32_t>(k) : v;  // made-up vehicles
        m.stamp_ns = variant == 0 ? INT64_MIN : 1'000'000'000 + static_cast<int64_t>(k);
        m.position_ned_m[0] = variant == 1 ? 1e9 : (variant == 2 ? nan : 0);
        m.rpy_rad[2] = variant == 0 ? nan : 0;
        m.quality = variant == 2 ? 77 : 0;
        if (variant == 3) m.position_ned_m[2] = 1e30;
        navw.write(m);
        // a pose that passes every check but its fix correction (NaN, then 1e30)
        helimap_msg_NavState fc{};
        fc.vehicle_id = v;
        fc.stamp_ns = 1'000'000'000 + static_cast<int64_t>(k);
        fc.fix_correction_ned_m[1] = k % 2 ? 1e30 : nan;
        navw.write(fc);
        // position fixes that claim to know: NaN offsets, a negative or NaN covariance, a 10 km offset
        helimap_msg_PositionFix f{};
        f.vehicle_id = v;
        f.seq = k;
        f.stamp_ns = variant == 0 ? INT64_MIN : 1'000'000'000;
        f.status = variant == 3 ? 200 : helimap_msg_FIX_OK;
        f.offset_ned_m[0] = variant == 1 ? nan : (variant == 2 ? 1e4 : 0.5);
        for (float& c : f.covariance_m2) c = variant == 0 ? -1.f : (variant == 1 ? nanf : 0.f);
        f.covariance_m2[0] = f.covariance_m2[3] = f.covariance_m2[5] = variant == 2 ? 0.01f : f.covariance_m2[0];
        fixw.write(f);
        helimap_msg_LocalMapSnapshot ls{};
        ls.vehicle_id = v;
        ls.seq = k;
        ls.cell_size_m = variant == 0 ? nanf : 0.5f;
        ls.origin_ned_m[0] = variant == 1 ? 1e30 : 0;
        std::vector<helimap_msg_MapBox> one(1, bad[k % bad.size()]);
        if (k % 32 == 5)
          dds::borrow(ls.boxes, big);  // 10^6 boxes in one sample
        else
          dds::borrow(ls.boxes, one);
        snap.write(ls);
        helimap_msg_MapDelta d{};
        d.vehicle_id = variant == 3 ? 2 : v;  // another vehicle's id from this partition
        d.seq = k;
        d.fencing_token = variant == 0 ? UINT64_MAX : 1000 + k;  // forged and future tokens
        d.base_version = variant == 1 ? UINT64_MAX : 0;          // versions going back
        d.version = variant == 2 ? UINT64_MAX - 1 : (1ULL << 32) | (k + 1);
        d.leaf_encoding = variant == 3 ? 9 : 0;
        dds::borrow(d.leaves, one);
        delta.write(d);
        helimap_msg_LockRequest r{};
        r.requester_id = variant == 3 ? 1000 + static_cast<uint32_t>(k) : v;
        r.request_id = k;
        r.lease_ns = INT64_MAX;
        r.renew = variant == 1;
        r.token = variant == 1 ? 777 : 0;
        req.write(r);
        helimap_msg_LockRelease lr{};
        lr.requester_id = variant == 2 ? 2 : v;  // another vehicle's lease
        lr.token = k;
        rel.write(lr);
        helimap_msg_Route ro{};
        ro.vehicle_id = v;
        ro.speed_mps = variant == 0 ? nan : 1e30;
        ro.hover_s = 1e30;
        dds::borrow(ro.waypoints, wps);
        route.write(ro);
        helimap_msg_MapQueryRequest q{};
        q.client_id = k;
        q.request_id = k;
        q.map_id = variant == 3 ? 999 : 0;
        q.kind = static_cast<uint8_t>(variant == 2 ? 200 : 4);
        q.point[0] = nan;
        q.point2[0] = 1e30;
        q.range_m = 1e30;
        q.clearance_m = -1;
        query.write(q);
        helimap_msg_MapSnapshotRequest sr{};
        sr.client_id = k;
        sr.request_id = k;
        sr.map_id = variant == 3 ? 77 : 0;
        sr.max_chunk_bytes = variant == 0 ? 1 : UINT32_MAX;
        sreq.write(sr);
        // diagnostics of its own vehicle with hostile texts and counters: unnamed or 5000 counters,
        // a 10 kB message, made-up component names (a new one each time)
        static const std::string long_text(10000, 'x');
        static std::vector<helimap_msg_Counter> counters_many(5000, helimap_msg_Counter{const_cast<char*>("c"), 1});
        static std::vector<helimap_msg_Counter> counters_unnamed(3, helimap_msg_Counter{nullptr, 1});
        const std::string comp = "made_up_" + std::to_string(k);
        helimap_msg_Diagnostics dg{};
        dg.vehicle_id = v;
        dg.component = const_cast<char*>(variant == 0 ? long_text.c_str() : comp.c_str());
        dg.message = const_cast<char*>(variant == 1 ? long_text.c_str() : "");
        if (variant == 2) dds::borrow(dg.counters, counters_many);
        if (variant == 3 && k % 8 == 3) dds::borrow(dg.counters, counters_unnamed);
        diagw.write(dg);
        n += 10;
        std::this_thread::sleep_for(20ms);
      }
      std::printf("hostile done %llu\n", static_cast<unsigned long long>(n));
      std::fflush(stdout);
      return 0;
    }
    if (mode == "raw-delta" && argc >= 3) {
      const uint32_t v = static_cast<uint32_t>(std::atoi(argv[2]));
      Pub<helimap_msg_MapDelta> delta(p, dds::topics::kMapDelta, dds::profiles::delta());
      const bool matched = delta.waitForReaders(1, 8s);
      std::vector<helimap_msg_MapBox> boxes(1);
      boxes[0] = {{-50, -50, -50}, {50, 50, 50}, 3000};
      for (int k = 0; k < 10; ++k) {
        helimap_msg_MapDelta d{};
        d.vehicle_id = v;
        d.seq = 100 + k;
        d.fencing_token = 1;
        d.version = (1ULL << 32) | (100 + k);
        dds::borrow(d.leaves, boxes);
        delta.write(d);
        std::this_thread::sleep_for(50ms);
      }
      std::printf("%s\n", matched ? "sent" : "no reader");
      std::this_thread::sleep_for(500ms);
      return 0;
    }
    if (mode == "delta" && argc >= 4) {
      const uint32_t v = static_cast<uint32_t>(std::atoi(argv[2]));
      const int32_t value = std::atoi(argv[3]);
      const auto lq = dds::profiles::lock();
      Pub<helimap_msg_LockRequest> req(p, dds::topics::kLockRequest, lq);
      Pub<helimap_msg_LockRelease> rel(p, dds::topics::kLockRelease, lq);
      dds::Subscription<helimap_msg_LockGrant> gr(p, dds::topics::kLockGrant, lq);
      const auto all = dds::profiles::delta();
      Pub<helimap_msg_MapDelta> delta(p, dds::topics::kMapDelta, all);
      dds::Subscription<helimap_msg_DeltaAck> ar(p, dds::topics::kDeltaAck, all);
      req.waitForReaders(1, 8s);
      gr.waitForWriters(1, 3s);
      uint64_t token = 0;
      for (int k = 0; k < 6 && !token; ++k) {
        helimap_msg_LockRequest r{};
        r.requester_id = v;
        r.request_id = 1 + k;
        r.lease_ns = 2'000'000'000;
        req.write(r);
        dds::waitFor(
            [&] {
              gr.take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
                if (g.requester_id == v && g.status == helimap_msg_LOCK_GRANTED) token = g.token;
              });
              return token != 0;
            },
            1000ms);
      }
      if (!token) {
        std::puts("no grant");
        return 4;
      }
      std::printf("granted token=%llu\n", static_cast<unsigned long long>(token));
      std::vector<helimap_msg_MapBox> boxes(1);
      boxes[0] = {{0, 0, 0}, {0.5f, 0.5f, 0.5f}, value};
      helimap_msg_MapDelta d{};
      d.vehicle_id = v;
      d.seq = 1;
      d.fencing_token = token;
      d.version = (1ULL << 32) | 1;
      dds::borrow(d.leaves, boxes);
      delta.write(d);
      int result = -1;
      dds::waitFor(
          [&] {
            ar.take([&](const helimap_msg_DeltaAck& a, const dds_sample_info_t&) {
              if (a.vehicle_id == v && a.seq == 1) result = a.result;
            });
            return result >= 0;
          },
          5000ms);
      helimap_msg_LockRelease r{};
      r.requester_id = v;
      r.token = token;
      rel.write(r);
      std::printf("ack %d\n", result);
      std::fflush(stdout);
      std::this_thread::sleep_for(300ms);
      return result == 0 ? 0 : 5;
    }
  } catch (const std::exception& e) {
    std::printf("refused: %s\n", e.what());
    return 3;
  }
  if (mode == "all") {
    const uint32_t v = argc > 2 ? static_cast<uint32_t>(std::atoi(argv[2])) : 1;
    const auto q = dds::Qos::reliableAll(std::chrono::milliseconds(1000));
    testing::SampleStore st;
    Pub<helimap_msg_ScanBatch> a(p, "probe/ScanBatch", q);
    Pub<helimap_msg_NavState> b(p, "probe/NavState", q);
    Pub<helimap_msg_LocalMapSnapshot> c(p, "probe/LocalMapSnapshot", q);
    Pub<helimap_msg_MapDelta> d(p, "probe/MapDelta", q);
    Pub<helimap_msg_DeltaAck> e(p, "probe/DeltaAck", q);
    Pub<helimap_msg_LockRequest> f(p, "probe/LockRequest", q);
    Pub<helimap_msg_LockGrant> g(p, "probe/LockGrant", q);
    Pub<helimap_msg_LockRelease> h(p, "probe/LockRelease", q);
    Pub<helimap_msg_SharedMapDelta> i(p, "probe/SharedMapDelta", q);
    Pub<helimap_msg_MapStats> j(p, "probe/MapStats", q);
    Pub<helimap_msg_Diagnostics> k(p, "probe/Diagnostics", q);
    std::puts("ready");
    std::fflush(stdout);
    for (int n = 0; n < 600; ++n) {
      auto pub = [&](auto& w, auto m) {
        fill(st, m, v);
        w.write(m);
      };
      pub(a, helimap_msg_ScanBatch{});
      pub(b, helimap_msg_NavState{});
      pub(c, helimap_msg_LocalMapSnapshot{});
      pub(d, helimap_msg_MapDelta{});
      pub(e, helimap_msg_DeltaAck{});
      pub(f, helimap_msg_LockRequest{});
      pub(g, helimap_msg_LockGrant{});
      pub(h, helimap_msg_LockRelease{});
      pub(i, helimap_msg_SharedMapDelta{});
      pub(j, helimap_msg_MapStats{});
      pub(k, helimap_msg_Diagnostics{});
      std::this_thread::sleep_for(100ms);
    }
    return 0;
  }
  if (mode == "nav" && argc >= 5) {
    const int n = std::atoi(argv[2]), count = std::atoi(argv[3]), lease = std::atoi(argv[4]);
    const auto q = dds::Qos::state(1, std::chrono::milliseconds(lease));  // the lease under test
    dds::Topic<helimap_msg_NavState> t(p, dds::topics::kNavState, q);
    dds::Writer<helimap_msg_NavState> w(p, t, q);
    testing::SampleStore st;
    for (int k = 0; k < count; ++k)
      for (int v = 1; v <= n; ++v) {
        helimap_msg_NavState m{};
        fill(st, m, static_cast<uint32_t>(v));
        m.stamp_ns = 1000 * k + v;  // the last sample of vehicle v: stamp 1000*(count-1)+v
        w.write(m);
      }
    std::puts("ready");
    std::fflush(stdout);
    for (int k = 0; k < 1200; ++k) {
      helimap_msg_NavState m{};
      fill(st, m, 1);
      m.stamp_ns = 1000 * (count - 1) + 1;  // keep vehicle 1's last stamp unchanged
      std::this_thread::sleep_for(50ms);
    }
    return 0;
  }
  if (mode == "lock-holder" && argc >= 4) {
    const uint32_t v = static_cast<uint32_t>(std::atoi(argv[2]));
    const int lease = std::atoi(argv[3]);
    const auto lq = dds::profiles::lock();
    Pub<helimap_msg_LockRequest> req(p, dds::topics::kLockRequest, lq);
    dds::Topic<helimap_msg_LockGrant> gt(p, dds::topics::kLockGrant, lq);
    dds::Reader<helimap_msg_LockGrant> gr(p, gt, lq);
    const auto all = dds::profiles::delta();
    Pub<helimap_msg_MapDelta> delta(p, dds::topics::kMapDelta, all);
    dds::Topic<helimap_msg_DeltaAck> at(p, dds::topics::kDeltaAck, all);
    dds::Reader<helimap_msg_DeltaAck> ar(p, at, all);
    req.waitForReaders(1, 10s);
    delta.waitForReaders(1, 10s);
    helimap_msg_LockRequest r{};
    r.requester_id = v;
    r.request_id = 1;
    r.lease_ns = lease * 1000000LL;
    req.write(r);
    uint64_t token = 0;
    for (int k = 0; k < 1000 && !token; ++k) {
      gr.take([&](const helimap_msg_LockGrant& g, const dds_sample_info_t&) {
        if (g.requester_id == v && g.status == helimap_msg_LOCK_GRANTED) token = g.token;
      });
      std::this_thread::sleep_for(10ms);
    }
    std::printf("granted token=%llu\n", static_cast<unsigned long long>(token));
    std::fflush(stdout);
    auto last = std::chrono::steady_clock::now();
    for (int k = 0; k < 3000; ++k) {
      std::this_thread::sleep_for(10ms);
      const auto now = std::chrono::steady_clock::now();
      if (now - last > std::chrono::milliseconds(lease)) {
        // we were stopped past our lease: write as if we still held it
        testing::SampleStore st;
        helimap_msg_MapDelta d{};
        fill(st, d, v);
        d.leaf_encoding = 0;  // the leaves travel in `leaves` (the canonical sample carries packed ones too)
        d.packed_leaf_count = 0;
        d.packed_leaves = {};
        d.fencing_token = token;
        d.base_version = 0;
        d.version = (1ULL << 32) | 10;
        d.seq = (1ULL << 32) | 1;
        delta.write(d);
        int result = -1;
        for (int w = 0; w < 500 && result < 0; ++w) {
          ar.take([&](const helimap_msg_DeltaAck& a, const dds_sample_info_t&) {
            if (a.vehicle_id == v) result = a.result;
          });
          std::this_thread::sleep_for(10ms);
        }
        std::printf("delta result=%d\n", result);
        std::fflush(stdout);
        return 0;
      }
      last = now;
    }
    return 0;
  }
  std::fprintf(stderr, "usage: helimap-test-probe all V | nav N COUNT LEASE_MS | lock-holder V LEASE_MS\n");
  return 2;
}

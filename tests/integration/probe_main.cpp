// helimap-test-probe: a DDS peer for the integration tests.
//   all VEHICLE            publish a canonical sample of every topic type, every 100 ms
//   nav N COUNT LEASE_MS   publish COUNT NavState per vehicle 1..N (transient-local),
//                          then keep vehicle 1 alive at 20 Hz (liveliness lease LEASE_MS)
//   lock-holder V LEASE_MS take the merger's lock and never release it; after being
//                          stopped (SIGSTOP) past the lease, send a delta with the old
//                          token and print the merger's answer
#include "samples.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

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
  dds::Participant p(domain());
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

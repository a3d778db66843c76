// DDS layer across processes: every topic type intact, transient-local late
// joiners, liveliness loss on SIGKILL, and the named QoS profiles read back.
#include "helpers.hpp"
#include "samples.hpp"

#include "helimap/runtime/component.hpp"

#include <catch2/catch.hpp>

#include <iostream>
#include <map>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;

namespace {
template <class T>
bool receiveOne(const dds::Participant& p, const char* topic, uint32_t vid) {
  const auto q = dds::Qos::reliableAll(std::chrono::milliseconds(1000));
  dds::Topic<T> t(p, topic, q);
  dds::Reader<T> r(p, t, q);
  testing::SampleStore st;
  T expected{};
  testing::fill(st, expected, vid);
  bool got = false, same = false;
  for (int i = 0; i < 1000 && !got; ++i) {
    r.take([&](const T& s, const dds_sample_info_t&) {
      if (got) return;
      got = true;
      same = testing::equal(s, expected, st);
    });
    std::this_thread::sleep_for(10ms);
  }
  INFO("topic " << topic);
  CHECK(got);
  return same;
}
}  // namespace

TEST_CASE("every topic type crosses processes with every field intact", "[integration][dds]") {
  Child probe({testing::binDir() + "/helimap-test-probe", "all", "3"});
  REQUIRE(probe.waitFor("ready", 10s));
  dds::Participant p(testing::testDomain());
  CHECK(receiveOne<helimap_msg_ScanBatch>(p, "probe/ScanBatch", 3));
  CHECK(receiveOne<helimap_msg_NavState>(p, "probe/NavState", 3));
  CHECK(receiveOne<helimap_msg_LocalMapSnapshot>(p, "probe/LocalMapSnapshot", 3));
  CHECK(receiveOne<helimap_msg_MapDelta>(p, "probe/MapDelta", 3));
  CHECK(receiveOne<helimap_msg_DeltaAck>(p, "probe/DeltaAck", 3));
  CHECK(receiveOne<helimap_msg_LockRequest>(p, "probe/LockRequest", 3));
  CHECK(receiveOne<helimap_msg_LockGrant>(p, "probe/LockGrant", 3));
  CHECK(receiveOne<helimap_msg_LockRelease>(p, "probe/LockRelease", 3));
  CHECK(receiveOne<helimap_msg_SharedMapDelta>(p, "probe/SharedMapDelta", 3));
  CHECK(receiveOne<helimap_msg_MapStats>(p, "probe/MapStats", 3));
  CHECK(receiveOne<helimap_msg_Diagnostics>(p, "probe/Diagnostics", 3));
}

TEST_CASE("a transient-local late joiner receives the last sample of each vehicle", "[integration][dds]") {
  Child probe({testing::binDir() + "/helimap-test-probe", "nav", "3", "5", "300"});
  REQUIRE(probe.waitFor("ready", 10s));
  std::this_thread::sleep_for(300ms);  // everything is written before we exist
  dds::Participant p(testing::testDomain());
  const auto q = dds::Qos::state(1, 300ms);
  dds::Topic<helimap_msg_NavState> t(p, dds::topics::kNavState, q);
  dds::Reader<helimap_msg_NavState> r(p, t, dds::Qos::state(16, 300ms));
  std::map<uint32_t, std::vector<int64_t>> got;
  for (int i = 0; i < 200; ++i) {
    r.take([&](const helimap_msg_NavState& s, const dds_sample_info_t&) { got[s.vehicle_id].push_back(s.stamp_ns); });
    if (got.size() == 3) break;
    std::this_thread::sleep_for(10ms);
  }
  std::this_thread::sleep_for(200ms);
  r.take([&](const helimap_msg_NavState& s, const dds_sample_info_t&) { got[s.vehicle_id].push_back(s.stamp_ns); });
  REQUIRE(got.size() == 3);
  for (uint32_t v = 1; v <= 3; ++v) {
    INFO("vehicle " << v);
    REQUIRE(got[v].size() == 1);       // durability_service depth 1: the last one only
    CHECK(got[v][0] == 1000 * 4 + v);  // the 5th (last) sample of that vehicle
  }
}

TEST_CASE("liveliness loss is seen within the lease when the writer is SIGKILLed", "[integration][dds]") {
  Child probe({testing::binDir() + "/helimap-test-probe", "nav", "1", "1", "300"});
  REQUIRE(probe.waitFor("ready", 10s));
  dds::Participant p(testing::testDomain());
  dds::Topic<helimap_msg_NavState> t(p, dds::topics::kNavState, dds::Qos::state(1, 300ms));
  dds::Qos rq = dds::Qos::state(1, 300ms);
  rq.livelinessAutomatic(std::chrono::nanoseconds(DDS_INFINITY));
  dds::Reader<helimap_msg_NavState> r(p, t, rq);
  REQUIRE(dds::waitFor([&] { return r.liveliness().alive_count == 1; }, 10s));
  const auto t0 = std::chrono::steady_clock::now();
  probe.signal(SIGKILL);
  REQUIRE(dds::waitFor([&] { return r.liveliness().alive_count == 0; }, 5s));
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "liveliness lost after " << ms << " ms (lease 300 ms)" << std::endl;
  CHECK(ms <= 300 + 150);  // the lease, plus scheduling noise of a loaded 2-core machine
}

TEST_CASE("every topic's QoS profile (dds::profiles) reads back from a real writer as documented",
          "[integration][dds][qos]") {
  dds::Participant p(testing::testDomain());
  struct Expect {
    const char* topic;
    dds::Qos qos;
    dds_durability_kind_t durability;
    dds_history_kind_t history;
    int32_t depth;  // keep-last depth (writer history), or -1 for keep-all
    dds_duration_t max_blocking;
    dds_duration_t deadline;  // DDS_INFINITY when none
    dds_duration_t lease;     // liveliness lease, DDS_INFINITY when none
  };
  const dds_duration_t inf = DDS_INFINITY;
  const std::vector<Expect> table{
      {dds::topics::kScanBatch, dds::profiles::scan(), DDS_DURABILITY_VOLATILE, DDS_HISTORY_KEEP_LAST, 1024,
       DDS_MSECS(100), DDS_MSECS(500), DDS_MSECS(1000)},
      {dds::topics::kNavState, dds::profiles::nav(), DDS_DURABILITY_TRANSIENT_LOCAL, DDS_HISTORY_KEEP_LAST, 1,
       DDS_MSECS(100), inf, DDS_MSECS(300)},
      {dds::topics::kLocalMap, dds::profiles::snapshot(), DDS_DURABILITY_TRANSIENT_LOCAL, DDS_HISTORY_KEEP_LAST, 64,
       DDS_MSECS(2000), inf, DDS_MSECS(1000)},
      {dds::topics::kMapDelta, dds::profiles::delta(), DDS_DURABILITY_VOLATILE, DDS_HISTORY_KEEP_ALL, -1,
       DDS_MSECS(5000), inf, inf},
      {dds::topics::kLockRequest, dds::profiles::lock(), DDS_DURABILITY_VOLATILE, DDS_HISTORY_KEEP_ALL, -1,
       DDS_MSECS(200), inf, inf},
      {dds::topics::kMapStats, dds::profiles::stats(), DDS_DURABILITY_TRANSIENT_LOCAL, DDS_HISTORY_KEEP_LAST, 1,
       DDS_MSECS(100), inf, DDS_MSECS(5000)},
      {dds::topics::kSharedMapDelta, dds::profiles::sharedDelta(), DDS_DURABILITY_TRANSIENT_LOCAL,
       DDS_HISTORY_KEEP_LAST, 4, DDS_MSECS(2000), inf, DDS_MSECS(5000)},
  };
  for (const auto& e : table) {
    INFO("topic " << e.topic);
    dds::Topic<helimap_msg_NavState> t(p, std::string("qos/") + e.topic, e.qos);
    dds::Writer<helimap_msg_NavState> w(p, t, e.qos);
    dds_qos_t* q = dds_create_qos();
    REQUIRE(dds_get_qos(w.handle(), q) == DDS_RETCODE_OK);
    dds_durability_kind_t dk;
    REQUIRE(dds_qget_durability(q, &dk));
    CHECK(dk == e.durability);
    dds_history_kind_t hk;
    int32_t depth;
    REQUIRE(dds_qget_history(q, &hk, &depth));
    CHECK(hk == e.history);
    if (e.depth >= 0) CHECK(depth == e.depth);
    if (dk == DDS_DURABILITY_TRANSIENT_LOCAL) {
      dds_duration_t delay;
      dds_history_kind_t shk;
      int32_t sdepth, ms, mi, mspi;
      REQUIRE(dds_qget_durability_service(q, &delay, &shk, &sdepth, &ms, &mi, &mspi));
      CHECK(sdepth == e.depth);  // what a late joiner gets
    }
    dds_reliability_kind_t rk;
    dds_duration_t mb;
    REQUIRE(dds_qget_reliability(q, &rk, &mb));
    CHECK(rk == DDS_RELIABILITY_RELIABLE);
    CHECK(mb == e.max_blocking);
    dds_duration_t d = 0;
    if (dds_qget_deadline(q, &d)) CHECK(d == e.deadline);
    dds_liveliness_kind_t lk;
    dds_duration_t lease = 0;
    if (dds_qget_liveliness(q, &lk, &lease)) CHECK(lease == e.lease);
    dds_delete_qos(q);
  }
}

TEST_CASE("a failing DDS call becomes an exception naming the call", "[integration][dds]") {
  CHECK_THROWS_WITH(dds::Participant(99999), Catch::Contains("dds_create_participant"));
}

TEST_CASE("a write that flow control holds past max_blocking is counted and dropped, not fatal (runtime::writeOrDrop)",
          "[integration][dds]") {
  dds::Participant p(testing::testDomain());
  dds::Participant other(testing::testDomain());
  const auto wq = dds::Qos::reliableAll(50ms);
  // a reliable keep-all reader that holds at most 2 samples and never takes them: the writer's
  // samples stay unacknowledged, its history fills, and a write blocks
  auto rq = dds::Qos::reliableAll(50ms);
  dds_qset_resource_limits(rq.get(), 2, DDS_LENGTH_UNLIMITED, DDS_LENGTH_UNLIMITED);
  dds::Topic<helimap_msg_LocalMapSnapshot> rt(other, dds::topics::kLocalMap, wq);
  dds::Reader<helimap_msg_LocalMapSnapshot> stalled(other, rt, rq);
  dds::Publication<helimap_msg_LocalMapSnapshot> pub(p, dds::topics::kLocalMap, wq);
  REQUIRE(pub.waitForReaders(1, 10s));
  runtime::Logger log("test");
  runtime::Health health;
  runtime::Context ctx{p, "test", 1, log, {}};
  std::vector<helimap_msg_MapBox> boxes(20000);
  helimap_msg_LocalMapSnapshot s{};
  s.vehicle_id = 1;
  dds::borrow(s.boxes, boxes);
  int sent = 0, dropped = 0;
  for (int i = 0; i < 200 && dropped < 3; ++i) {
    s.seq = static_cast<uint64_t>(i);
    if (runtime::writeOrDrop(ctx, health, pub, s, "test snapshot"))
      ++sent;
    else
      ++dropped;
  }
  std::cout << "writeOrDrop against a stalled reader: " << sent << " written, " << dropped << " timed out" << std::endl;
  CHECK(dropped == 3);
  CHECK(health.counter("write_timeouts") == 3);
}

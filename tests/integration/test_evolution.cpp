// Type evolution: a peer built from the next release's IDL (one member
// appended to NavState) and the current types exchange samples both ways.
#include "helpers.hpp"

#include "helimap/dds/dds.hpp"
#include "helimap/dds/types.hpp"

#include <catch2/catch.hpp>

using namespace helimap;
using namespace std::chrono_literals;
using testing::Child;

TEST_CASE("appendable types: a writer with one more member and a current reader exchange samples both ways",
          "[integration][dds][evolution]") {
  dds::Participant p(testing::testDomain());
  auto q = dds::Qos::reliableAll(std::chrono::milliseconds(1000));
  dds::Topic<helimap_msg_NavState> t(p, "helimap/evolution", q);
  {
    // next -> current: the current reader skips the member it does not know
    dds::Reader<helimap_msg_NavState> r(p, t, q);
    Child next({testing::binDir() + "/helimap-test-evolution-probe", "write", "7", "5"});
    std::vector<helimap_msg_NavState> got;
    REQUIRE(dds::waitFor(
        [&] {
          r.take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) { got.push_back(m); });
          return got.size() >= 5;
        },
        15s));
    INFO(next.output());
    CHECK(got[0].vehicle_id == 7);
    CHECK(got[4].stamp_ns == 1004);
    CHECK(got[4].position_ned_m[0] == 6.0);
    CHECK(got[4].quality == 1);
    CHECK(next.wait(10s) == 0);
  }
  {
    // current -> next: the next reader sees the appended member at its default
    Child next({testing::binDir() + "/helimap-test-evolution-probe", "read", "8", "3"});
    REQUIRE(next.waitFor("ready", 10s));
    dds::Writer<helimap_msg_NavState> w(p, t, q);
    REQUIRE(w.waitForReaders(1, 10s));
    for (int i = 0; i < 3; ++i) {
      helimap_msg_NavState m{};
      m.vehicle_id = 8;
      m.stamp_ns = 2000 + i;
      m.position_ned_m[0] = 2.5;
      m.quality = 2;
      w.write(m);
    }
    REQUIRE(next.wait(15s) == 0);
    const std::string out = next.output();
    INFO(out);
    CHECK_THAT(out, Catch::Contains("got vehicle_id=8 stamp_ns=2002 north=2.5 quality=2 next_field=0"));
  }
}

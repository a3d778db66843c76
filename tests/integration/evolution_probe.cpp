// helimap-test-evolution-probe: a peer built from the NEXT release's IDL (the
// current idl/helimap.idl with one member appended to NavState, generated at
// build time), talking to current-release processes over DDS. Raw Cyclone C
// API: it must not link the current types.
//   write ID N   publish N NavState (vehicle ID, next_field = 4242) on the nav topic
//   read ID N    print the first N NavState of vehicle ID received, with next_field
#include "helimap.h"  // the next release's types (this target's own idlc output)

#include <dds/dds.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s write|read VEHICLE COUNT\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[1];
  const uint32_t vehicle = static_cast<uint32_t>(std::atoi(argv[2]));
  const int count = std::atoi(argv[3]);
  const char* d = std::getenv("HELIMAP_DOMAIN");
  const dds_entity_t p = dds_create_participant(d ? static_cast<dds_domainid_t>(std::atoi(d)) : 0, nullptr, nullptr);
  if (p < 0) return 1;
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
  const dds_entity_t t = dds_create_topic(p, &helimap_msg_NavState_desc, "helimap/evolution", q, nullptr);
  if (t < 0) {
    std::fprintf(stderr, "topic: %s\n", dds_strretcode(t));
    return 1;
  }
  if (mode == "write") {
    const dds_entity_t w = dds_create_writer(p, t, q, nullptr);
    dds_publication_matched_status_t st{};
    for (int i = 0; i < 1000 && st.current_count == 0; ++i) {
      dds_get_publication_matched_status(w, &st);
      dds_sleepfor(DDS_MSECS(10));
    }
    if (st.current_count == 0) {
      std::fprintf(stderr, "no reader matched\n");
      return 1;
    }
    for (int i = 0; i < count; ++i) {
      helimap_msg_NavState m{};
      m.vehicle_id = vehicle;
      m.stamp_ns = 1000 + i;
      m.position_ned_m[0] = 1.5 * i;
      m.quality = 1;
      m.next_field = 4242;
      if (dds_write(w, &m) < 0) return 1;
    }
    std::puts("written");
    std::fflush(stdout);
    dds_sleepfor(DDS_MSECS(1500));  // let the reliable protocol deliver before we go
  } else {
    const dds_entity_t r = dds_create_reader(p, t, q, nullptr);
    std::puts("ready");
    std::fflush(stdout);
    int got = 0;
    for (int i = 0; i < 1000 && got < count; ++i) {
      void* buf[1] = {nullptr};
      dds_sample_info_t info;
      const int n = dds_take(r, buf, &info, 1, 1);
      if (n > 0 && info.valid_data) {
        const auto* m = static_cast<const helimap_msg_NavState*>(buf[0]);
        if (m->vehicle_id == vehicle) {
          std::printf("got vehicle_id=%u stamp_ns=%lld north=%.1f quality=%u next_field=%u\n", m->vehicle_id,
                      static_cast<long long>(m->stamp_ns), m->position_ned_m[0], m->quality, m->next_field);
          ++got;
        }
      }
      if (n > 0)
        dds_return_loan(r, buf, n);
      else
        dds_sleepfor(DDS_MSECS(10));
    }
    std::fflush(stdout);
    if (got < count) return 1;
  }
  dds_delete_qos(q);
  dds_delete(p);
  return 0;
}

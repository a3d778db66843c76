// helimap-replay --mcap: a recording published into a running mission.
#pragma once

#include <dds/dds.h>

#include <cstdint>
#include <string>
#include <vector>

namespace helimap::apps {

struct McapReplayArgs {
  std::string file;
  std::vector<std::string> topics;  // empty: every cdr channel of a helimap topic
  uint32_t vehicle = 0;             // 0: every sample, as the site; N: vehicle N's, in its partition
  double speed = 1.0;               // the recorded pace, this many times faster
  bool full = false;                // no pacing
  double wait_s = 10;               // for the mission's readers to match (and its clock)
  // the recorded stamps (*stamp_ns members, mission time) moved by one offset so that the first
  // replayed is "now" on the running mission's clock (helimap/clock): its processes refuse samples
  // stamped far from their clock
  bool restamp = true;
  dds_domainid_t domain = 0;
};

// 0 replayed, 1 unreadable file or damaged samples, 2 bad arguments, 3 DDS refused.
int replayMcap(const McapReplayArgs& a);

}  // namespace helimap::apps

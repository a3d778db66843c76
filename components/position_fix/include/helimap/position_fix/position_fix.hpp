// position_fix (one per vehicle): position fixes from the map while GPS is out
// (the thesis' footnote 1, §3.1, §9.2; docs/position-fix.md). It places the
// vehicle's laser end points with the raw nav estimate (NavState position less
// the fix correction the nav source added), registers the last window of them
// against a reference map — the shared map as it stood when the nav was last
// GOOD (a replica on board), or a prior map file — and publishes a PositionFix
// at rate_hz while the nav is DEGRADED (or always). The nav source fuses it.
// The reference never holds cells written from the sweeps being registered:
// the shared map is frozen at the dropout's start and the file does not change.
#pragma once

#include "helimap/core/geometry.hpp"
#include "helimap/core/position_fix.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/component.hpp"

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

namespace helimap::position_fix {

struct Options {
  enum class Reference { kShared, kFile };
  Reference reference = Reference::kShared;
  std::string prior_map;    // reference: file (.hmap: a vehicle map or a shared map)
  double rate_hz = 4.0;     // fixes per second
  bool always = false;      // also while GOOD (the nav source does not fuse those: a check of the map)
  double refresh_s = 10.0;  // reference shared, always: refreshed from the replica this often while GOOD
  double max_extrapolation_ms = 50;
  double pending_limit_s = 0.5;  // a batch waiting longer for its poses is dropped
  core::PositionFixerOptions fixer;
};

void describe(config::Schema& s, Options& o);

class PositionFix : public runtime::Component {
 public:
  PositionFix(runtime::Context ctx, Options o);
  void configure(dds::Executor& exec) override;

 private:
  void onNav();
  void onScan();
  void processPending();
  void tick();
  void freeze();

  Options opt_;
  core::PositionFixer fixer_;
  std::unique_ptr<live::ReplicaClient> replica_;
  std::shared_ptr<const core::KdTree> file_map_;
  std::unique_ptr<dds::Subscription<helimap_msg_NavState>> nav_reader_;
  std::unique_ptr<dds::Subscription<helimap_msg_ScanBatch>> scan_reader_;
  std::unique_ptr<dds::Publication<helimap_msg_PositionFix>> fix_writer_;
  core::PoseBuffer raw_poses_{2048};  // the raw estimate (published position less the fix correction)
  core::Vec3 correction_ = core::Vec3::Zero();
  bool have_nav_ = false, degraded_ = false;
  int64_t dropout_start_ns_ = INT64_MIN;  // the stamp of this dropout's first DEGRADED pose
  int64_t frozen_at_ns_ = -1;             // when the reference was last taken from the replica
  struct Pending {
    int64_t first_stamp_ns, period_ns, last_stamp_ns, received_ns;
    core::Pose mount;
    std::vector<helimap_msg_ScanSample> samples;
  };
  std::deque<Pending> pending_;
  uint64_t seq_ = 0;
};

runtime::ComponentSpec spec();

}  // namespace helimap::position_fix

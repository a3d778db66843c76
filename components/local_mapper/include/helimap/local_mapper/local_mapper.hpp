// local_mapper: integrates its vehicle's ScanBatch samples into the local map
// (thesis chapter 6), each with the pose interpolated at the sample's own
// stamp; publishes LocalMapSnapshot (conglomerated boxes) every update_rate
// updates, and the cells about to leave the grid when it moves.
// When the nav source's deadline or liveliness is lost it stops integrating
// and says so (diagnostics level 1, a warning), and resumes when poses return.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/io/background_writer.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/component.hpp"

#include <deque>
#include <memory>
#include <optional>

namespace helimap::local_mapper {

struct Options {
  core::LocalMapOptions local_map;
  core::BeamRotation beam_rotation = core::BeamRotation::kBody;  // kThesis: appendix C.9's order
  core::WindowCells window_cells = core::WindowCells::kBoxes;    // kEveryCell: appendix C.16's update
  int update_rate = 12;  // publish a snapshot every N integrated batches (~21 Hz at 250 Hz batches; the thesis: 4)
  int32_t conglomerate_tolerance = 0;  // local conglomeration before sending (§9.1.2)
  bool publish_evicted = true;         // hand cells leaving the grid to the global map
  bool snapshot_changed_only =
      true;  // snapshots carry the cells changed since the last one (false: the whole window, as the thesis)
  double max_extrapolation_ms = 50;                                         // never extrapolate a pose further
  double max_pose_gap_ms = 250;                                             // never interpolate across a larger nav gap
  core::PoseUncertainty pose_uncertainty = core::PoseUncertainty::kWeight;  // DEGRADED / uncertain poses
  double max_position_sigma_m = 2.0;
  double nav_deadline_ms = 250;  // a missed deadline stops integration
  double pending_limit_s = 2.0;  // a batch waiting longer for poses is dropped
  // a NavState or ScanBatch whose stamps are further than this from this process's clock when it
  // arrives (real ms) is refused: a clock stepped between the nav source, the driver and here would
  // pair samples with the poses of another moment (docs/reliability.md, "Clock faults"); 0: off
  // (an unpaced replay, whose stamps run ahead of the clock)
  double max_stamp_skew_ms = 1000;
  bool use_batch_range_limits = true;  // take min/max range from the ScanBatch
  core::SensorLimits limits;           // used when use_batch_range_limits is false (and for the FOV)
  double query_cpu_share = 0.25;       // of a core, per peer, for live queries (live::QueryBudget; 0: no limit)
  std::string frames_dir;  // when set: a window frame file every frame_period_s (Figures 8-5..8-11; helimap-mapctl
                           // report draws them)
  double frame_period_s = 2.0;
  // Read-back: what the window knows before its own laser sees it (its prior
  // layer; never exported, never in the deltas).
  enum class Readback { kOff, kShared, kPrior, kBoth } readback = Readback::kOff;
  std::string
      prior_file;  // a saved map (.hmap) or OctoMap file (.bt) loaded at start as the prior (readback prior / both)
  // target verification (with read-back): change events on helimap/map/changes
  int32_t verify_new_threshold = 1200;
  int32_t verify_vanished_threshold = -800;
};

void describe(config::Schema& s, Options& o);
// The mapping stage these options configure (what helimap-thesis runs offline).
core::LocalStageOptions stageOptions(const Options& o);

class LocalMapper : public runtime::Component {
 public:
  LocalMapper(runtime::Context ctx, Options o);
  void configure(dds::Executor& exec) override;
  [[nodiscard]] const core::LocalMap& map() const { return pipeline_.map(); }

 private:
  struct Pending {
    int64_t first_stamp_ns, period_ns, last_stamp_ns;
    float min_range_m, max_range_m;
    core::Pose mount;
    std::vector<helimap_msg_ScanSample> samples;
    int64_t received_ns;
  };
  void onScan();
  void onNav();
  // whether stamps [first, last] are within max_stamp_skew_ms of this process's clock at the moment
  // the sample was written (its DDS source timestamp; else counted)
  bool stampNear(int64_t first_ns, int64_t last_ns, int64_t written_realtime_ns, const char* counter, const char* what,
                 uint64_t n = 1);
  void processPending();
  bool integrate(const Pending& p);
  void publishSnapshot(uint8_t kind, std::span<const core::ValuedBox> boxes);
  // boxes of snapshots whose write timed out, sent first with the next one of their kind (bounded)
  std::vector<core::ValuedBox> carry_window_, carry_evicted_;
  static constexpr size_t kMaxCarry = size_t(1) << 20;
  void setNavLost(bool lost, const std::string& why);

  Options opt_;
  core::LocalPipeline pipeline_;
  core::LocalPipeline::BoxSink evicted_sink_, window_sink_;
  std::vector<core::TimedSample> timed_;
  std::vector<helimap_msg_MapBox> wire_;
  std::deque<Pending> pending_;
  bool nav_lost_ = false;
  int frame_ = 0;
  // window frames go to disk on a thread of their own: an fsync never holds up integration
  std::unique_ptr<io::BackgroundWriter> frame_writer_;
  runtime::Percentiles latency_us_;                // last sample's stamp -> integrated
  runtime::Percentiles arrival_us_;                // last sample's stamp -> the batch arrived here
  runtime::Percentiles sample_latency_us_{50000};  // each sample's stamp -> integrated
  int64_t oldest_unsnapped_ns_ = -1;               // oldest sample stamp integrated since the last window snapshot
  std::chrono::steady_clock::time_point last_integrated_{};
  void deactivate() override;
  void writeFrame();
  void countFrameWrites();
  void reportLatency();
  dds_instance_handle_t nav_writer_ = 0;  // our nav source's publication handle
  std::chrono::steady_clock::time_point last_nav_{};
  uint64_t snap_seq_ = 0;
  std::unique_ptr<dds::Subscription<helimap_msg_ScanBatch>> scan_reader_;
  std::unique_ptr<dds::Subscription<helimap_msg_NavState>> nav_reader_;
  std::unique_ptr<dds::Publication<helimap_msg_LocalMapSnapshot>> snap_writer_;
  std::unique_ptr<live::QueryServer> queries_;
  std::unique_ptr<live::ReplicaClient> replica_;
  std::unique_ptr<dds::Publication<helimap_msg_MapChangeEvent>> changes_writer_;
  uint64_t change_seq_ = 0;
  uint64_t window_reported_moves_ = ~uint64_t{0};  // the window's box is reported again after a move
  std::optional<core::KdTree> prior_map_;
  bool window_seeded_ = false;
  int32_t priorValue(const core::Box& b) const;
  void refreshWindowPrior();
};

// The component's description for a process main or helimap-container: its
// own Options, their schema, and a factory.
runtime::ComponentSpec spec();

}  // namespace helimap::local_mapper

// Offline replay: a recorded nav log and laser capture through the driver's
// parsing and plausibility filter, per-sample pose interpolation, the local
// map and the global map, in one process, as fast as it can (no DDS).
// Used by helimap-replay and by the accuracy test.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/local_map.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/position_fix.hpp"
#include "helimap/core/protocol.hpp"

#include <functional>
#include <istream>
#include <map>
#include <string>

namespace helimap::replay {

struct Options {
  Options() {
    tree.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
    tree.merge_tolerance = 1600;  // as config/global_mapper.yaml
    tree.merge_across_sign = false;
  }
  core::LocalMapOptions local_map;
  core::KdTreeOptions tree;
  core::ScanFilterOptions filter;
  int update_rate = 4;                 // global update every N batches
  int32_t conglomerate_tolerance = 0;  // local conglomeration
  bool binary = false;                 // capture holds binary frames
  double laser_t0_s = 0.0;             // nav time of the capture's first sample
  double max_extrapolation_ms = 50;
  double max_pose_gap_ms = 250;
  core::PoseUncertainty pose_uncertainty = core::PoseUncertainty::kWeight;
  double max_position_sigma_m = 2.0;
  size_t batch = 25;  // samples per local update (thesis: 25 at 20 Hz)
  // Position fixes from the map while the nav is DEGRADED (docs/position-fix.md): with a reference,
  // the laser's end points are registered against it at fix_rate_hz and the fixes fused into the
  // poses the map is made with, as helimap-position-fix and the nav source do in flight.
  std::shared_ptr<const core::KdTree> fix_reference;
  core::PositionFixerOptions fixer;
  core::FixFusionOptions fusion;
  double fix_rate_hz = 4;
  // Each nav row as the mapper gets it: stamp, the position used (with the fixes' correction), the raw
  // estimate's, and whether it was DEGRADED (position-fix figures; may be empty).
  std::function<void(int64_t, const core::Vec3&, const core::Vec3&, bool)> on_pose;
};

struct Summary {
  uint64_t lines = 0, hits = 0, misses = 0, recovered_angles = 0, no_pose = 0, outside_grid = 0;
  std::map<std::string, uint64_t> rejected;  // by reason
  uint64_t nav_rows = 0, nav_rejected = 0, nav_invalid = 0, nav_degraded = 0;
  uint64_t uncertain_pose = 0, weighted = 0;  // samples skipped / weighted down for their pose's uncertainty
  std::vector<std::string> nav_errors;        // first few, with line numbers
  size_t leaves = 0, nodes = 0, memory_bytes = 0;
  double seconds = 0, mission_s = 0;
  double max_batch_ms = 0;  // the longest batch: local map, global update and conglomeration together
  // binary captures: what the frame parser saw (docs/protocols.md)
  uint64_t frames = 0, blocks = 0, lost_slots = 0, out_of_order_frames = 0, sequence_restarts = 0, bad_crc = 0;
  // position fixes (with a fix_reference): attempts by status, fused, their CPU
  std::map<std::string, uint64_t> fixes;
  uint64_t fixes_fused = 0;
  double fix_cpu_s = 0;
};

// One row per second of mission time, for the scale figures (memory and CPU
// against distance flown).
struct TracePoint {
  double mission_s = 0;
  core::Vec3 sensor{0, 0, 0};  // the sensor's position (NED) at the row's last batch
  double distance_m = 0;       // flown so far (sum of the sensor's steps between rows)
  size_t tree_bytes = 0, leaves = 0;
  double cpu_s = 0;         // process CPU so far
  double max_batch_ms = 0;  // the longest batch within this second
};

// Throws std::runtime_error for a missing or unreadable file.
// progress(fraction) is called now and then.
Summary run(const Options& opt, const std::string& nav_csv, const std::string& laser_capture,
            const core::LaserCalibration& cal, core::KdTree& out_tree, const std::function<void(double)>& progress = {},
            const std::function<void(const TracePoint&)>& trace = {});
// The same on a nav log's text (named nav_name in messages) and a capture stream.
Summary run(const Options& opt, const std::string& nav_text, const std::string& nav_name, std::istream& laser,
            const core::LaserCalibration& cal, core::KdTree& out_tree, const std::function<void(double)>& progress = {},
            const std::function<void(const TracePoint&)>& trace = {});

}  // namespace helimap::replay

// The one mapping pipeline of a vehicle: pose buffer -> local map -> kd-tree,
// with the rule that moves cells from the local window into the global map.
//
// The flying processes and the offline tools run this same code:
//  * the local mapper process runs a LocalPipeline and publishes what its
//    sinks hand out (evicted cells and window updates) as LocalMapSnapshot;
//  * the global mapper process runs a GlobalPipeline on those snapshots;
//  * helimap-replay, helimap-bench and the accuracy test run a VehicleMapper,
//    which is the two stages wired together in one process (no DDS), so every
//    figure and score is of the code that flies.
//
// The rule (thesis §7.2, §9.1.2, and where helimap departs from it):
//  * every `update_rate` integrated batches the window is conglomerated into
//    boxes and handed on: only the cells changed since the last update
//    (`snapshot_changed_only`, what a Set-mode global map needs), or the whole
//    observed window (the thesis, for Add mode);
//  * a cell leaving the window as the grid moves is handed on at once when it
//    changed since the last update (Set mode; in Add mode the window updates
//    already carried it);
//  * the global map conglomerates after every `conglomerate_every` window
//    updates.
#pragma once

#include "helimap/core/geometry.hpp"
#include "helimap/core/kd_tree.hpp"
#include "helimap/core/local_map.hpp"
#include "helimap/core/prior_verify.hpp"
#include "helimap/core/protocol.hpp"

#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <span>
#include <utility>
#include <vector>

namespace helimap::core {

// A vehicle map's version: (incarnation, tree version). The incarnation is
// bumped at every start of a global mapper, so a restarted mapper's versions
// never collide with its earlier ones. Packed as (incarnation << 32 | tree) on
// the wire; 0 means "none: the receiver needs a full copy".
struct MapVersion {
  uint32_t incarnation = 0;
  uint32_t tree = 0;

  [[nodiscard]] static constexpr MapVersion unpack(uint64_t v) {
    return {static_cast<uint32_t>(v >> 32), static_cast<uint32_t>(v & 0xffffffffu)};
  }
  [[nodiscard]] constexpr uint64_t packed() const { return (static_cast<uint64_t>(incarnation) << 32) | tree; }
  [[nodiscard]] constexpr bool none() const { return packed() == 0; }
  friend constexpr bool operator==(MapVersion a, MapVersion b) { return a.packed() == b.packed(); }
};

// The sensor's pose on the body from a laser calibration: offset, rotation,
// and the beam's tilt below the body's x-y plane (a pitch of -tilt).
Pose sensorMount(const LaserCalibration& cal);

// ValuedBox (a world box with its value, what the local stage hands the global
// stage) is declared with the kd-tree, which takes a span of them.

// One range sample with its own stamp (sensor frame), as a driver produces it.
struct TimedSample {
  int64_t stamp_ns = 0;
  double azimuth_rad = 0;
  double elevation_rad = 0;
  double range_m = 0;
  bool no_return = false;
};

// A ray already in the world frame (benchmarks, dense sensors).
using WorldRay = RaySegment;

// What a sample's pose uncertainty does to it (the nav state's quality and
// position sigma; docs/accuracy.md). INVALID poses are never integrated.
enum class PoseUncertainty {
  kIgnore,        // every valid pose at full weight (the thesis)
  kSkipDegraded,  // samples on a DEGRADED pose are not integrated
  kWeight,        // updates scaled by min(1, (cell / (2 sigma))^2); none beyond max_position_sigma_m
};

// How a sample's beam is turned into the world (docs/thesis-departures.md).
enum class BeamRotation {
  kBody,    // beam in the sensor frame (azimuth, elevation), then the mount, then the body: R_body R_mount d
  kThesis,  // appendix C.9 as printed: the body's x axis turned by the mount, then by the azimuth about the
            // world's z: Rz(az) R_mount R_body e_x (right only without roll and pitch)
};

// What a window update hands the global map.
enum class WindowCells {
  kBoxes,      // the known cells conglomerated into boxes (§9.1.2)
  kEveryCell,  // every cell of the window as its own box, unknown ones too, x then y then z (C.16); only
               // with snapshot_changed_only false (the constructor refuses it otherwise) and for a global
               // map in add mode (in set mode the window's unknown cells would overwrite what it knew).
               // Corners are the window's corner + i cells in double; C.16 accumulates them in float.
};

struct LocalStageOptions {
  LocalMapOptions local_map;
  BeamRotation beam_rotation = BeamRotation::kBody;
  WindowCells window_cells = WindowCells::kBoxes;
  int update_rate = 4;                 // hand the window on every N integrated batches
  int32_t conglomerate_tolerance = 0;  // local conglomeration before handing on (§9.1.2)
  bool snapshot_changed_only = true;   // only cells changed since the last update (false: the whole window)
  bool hand_on_evicted = true;         // hand cells leaving the grid on
  double max_extrapolation_ms = 50;    // never extrapolate a pose further
  double max_pose_gap_ms = 250;        // never interpolate across a larger nav gap
  size_t pose_capacity = 4096;         // poses kept (at 100 Hz: 40 s)
  PoseUncertainty pose_uncertainty = PoseUncertainty::kWeight;
  double max_position_sigma_m = 2.0;  // kWeight: samples on a less certain pose are not integrated
  bool verify_prior = false;          // compare own evidence with the prior layer at every window update
  VerifyOptions verify;
};

// Counts of one integrate() call, by outcome.
struct BatchCounts {
  std::array<uint64_t, 6> by_result{};  // indexed by SampleResult
  uint64_t no_pose = 0;                 // no pose at the sample's stamp
  uint64_t uncertain_pose = 0;          // skipped: the pose was DEGRADED (kSkipDegraded) or too uncertain
  double weight = 1;                    // the weight the batch's updates were given
  bool window_handed_on = false;
  [[nodiscard]] uint64_t of(SampleResult r) const { return by_result[static_cast<size_t>(r)]; }
};

class LocalPipeline {
 public:
  using BoxSink = std::function<void(std::span<const ValuedBox>)>;
  explicit LocalPipeline(const LocalStageOptions& o);

  // A pose of the vehicle's body; false when it is rejected (non-finite, or
  // not newer than the last).
  // position_sigma_m: its 1-sigma position uncertainty (0: unknown, taken
  // as certain); degraded: the nav source flagged it DEGRADED.
  bool pushPose(const StampedPose& p, double position_sigma_m = 0, bool degraded = false);
  // Whether a sample stamped t can be given a pose now (t at most
  // max_extrapolation_ms past the newest pose).
  [[nodiscard]] bool posesCover(int64_t t_ns) const;

  // Integrates one batch: each sample with the body pose interpolated at its
  // own stamp, composed with `mount`. The grid first follows the batch's last
  // sensor position (cells leaving it go to `evicted`); every update_rate
  // batches the window goes to `window`.
  BatchCounts integrate(std::span<const TimedSample> samples, const Pose& mount, const SensorLimits& limits,
                        const BoxSink& evicted, const BoxSink& window);
  // The same for rays already in the world frame (sensor at `sensor_position`).
  // t_s: the rays' time in seconds (the clock end points are confirmed on, LocalMap::setTime); NaN: the
  // clock stays where it is, and an unconfirmed end point waits until its cell leaves or the list is full.
  BatchCounts integrateRays(std::span<const WorldRay> rays, const Vec3& sensor_position, const BoxSink& evicted,
                            const BoxSink& window, double t_s = std::numeric_limits<double>::quiet_NaN());
  // At the end: the window's cells not yet handed on (observed, changed since
  // the last update) go to `window`.
  void finish(const BoxSink& window);

  // A-priori values for cells entering the window (the shared map read back,
  // a prior map file); they go to the window's prior layer only.
  void setSeed(LocalMap::SeedFn seed) { seed_ = std::move(seed); }
  // Refreshes the prior of the window's cells inside `world`.
  size_t setPrior(const Box& world, int32_t value) { return map_.setPrior(world, value); }

  [[nodiscard]] const LocalMap& map() const { return map_; }
  [[nodiscard]] const PoseBuffer& poses() const { return poses_; }
  // The weight pose_uncertainty gives a pose of this sigma and flag (0: skip).
  [[nodiscard]] double poseWeight(double position_sigma_m, bool degraded) const;
  // The change events found since the last call (verify_prior).
  std::vector<ChangeEvent> takeEvents() { return std::exchange(events_, {}); }
  [[nodiscard]] uint64_t confirmedCells() const { return verifier_.confirmed(); }
  [[nodiscard]] const LocalStageOptions& options() const { return opt_; }
  [[nodiscard]] uint64_t updates() const { return updates_; }

 private:
  void follow(const Vec3& p, const BoxSink& evicted);
  void handOnWindow(const BoxSink& window, bool changed_only);

  LocalStageOptions opt_;
  LocalMap map_;
  PoseBuffer poses_;
  struct PoseQuality {
    int64_t stamp_ns;
    float sigma_m;
    bool degraded;
  };
  std::deque<PoseQuality> quality_;  // beside poses_, same stamps; kept only while some pose is uncertain
  size_t uncertain_records_ = 0;     // of them, degraded or with a sigma
  [[nodiscard]] double weightAt(int64_t t_ns) const;
  LocalMap::SeedFn seed_;
  PriorVerifier verifier_;
  std::vector<ChangeEvent> events_;
  uint64_t updates_ = 0;
  std::vector<SensorSample> samples_;
  std::vector<SampleResult> results_;
  std::vector<ValuedBox> boxes_;
};

struct GlobalStageOptions {
  KdTreeOptions tree;
  int conglomerate_every = 1;  // conglomerate every N window updates
  bool apply_evicted = true;   // Set mode: apply the cells leaving the local grid
};

struct GlobalStageStats {
  uint64_t windows = 0, evictions = 0, boxes = 0, bad_boxes = 0, merges = 0;
  double cpu_s = 0;  // time spent in the global map (adds and conglomeration)
};

class GlobalPipeline {
 public:
  explicit GlobalPipeline(const GlobalStageOptions& o);
  // Cells that left a local window. Ignored in Add mode (the window updates
  // carried them) or when apply_evicted is off. Returns the boxes applied.
  size_t applyEvicted(std::span<const ValuedBox> boxes);
  // A window update; conglomerates every conglomerate_every updates.
  size_t applyWindow(std::span<const ValuedBox> boxes);
  // The last cells of a window at the end (not a periodic update).
  size_t applyFinal(std::span<const ValuedBox> boxes);
  // Conglomerates now (at the end of a mission, before a final save).
  size_t conglomerate();

  [[nodiscard]] const KdTree& tree() const { return tree_; }
  KdTree& tree() { return tree_; }
  [[nodiscard]] const GlobalStageStats& stats() const { return stats_; }
  [[nodiscard]] const GlobalStageOptions& options() const { return opt_; }

 private:
  size_t apply(std::span<const ValuedBox> boxes);
  GlobalStageOptions opt_;
  KdTree tree_;
  GlobalStageStats stats_;
};

// Both stages of one vehicle in one process.
class VehicleMapper {
 public:
  VehicleMapper(const LocalStageOptions& local, const GlobalStageOptions& global);

  bool pushPose(const StampedPose& p, double position_sigma_m = 0, bool degraded = false) {
    return local_.pushPose(p, position_sigma_m, degraded);
  }
  BatchCounts integrate(std::span<const TimedSample> samples, const Pose& mount, const SensorLimits& limits);
  BatchCounts integrateRays(std::span<const WorldRay> rays, const Vec3& sensor_position,
                            double t_s = std::numeric_limits<double>::quiet_NaN());
  // The rest of the window into the global map, then a conglomeration.
  void finish();

  [[nodiscard]] const LocalPipeline& local() const { return local_; }
  [[nodiscard]] const GlobalPipeline& global() const { return global_; }
  GlobalPipeline& global() { return global_; }
  [[nodiscard]] const KdTree& tree() const { return global_.tree(); }

 private:
  LocalPipeline local_;
  GlobalPipeline global_;
  LocalPipeline::BoxSink evicted_, window_;
};

}  // namespace helimap::core

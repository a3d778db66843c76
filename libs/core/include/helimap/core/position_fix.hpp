// Position fixes from the map while GPS is out (the thesis "A Mapping System for
// an Autonomous Helicopter", footnote 1, §3.1 and §9.2; docs/position-fix.md).
//
// When GPS drops out, the nav estimate drifts with the IMU. The laser's end
// points of the last second, placed with that estimate, land beside the walls
// a map made before shows; the shift that puts them back on the walls is a
// measurement of the drift, which the nav source fuses.
//
//  * DistanceField: the distance from each point of a region to the nearest
//    occupied cell of a reference map (a leaf's centre; a large leaf gives a
//    lattice of centres), by an exact separable Euclidean distance transform on
//    a grid, truncated. Trilinear between grid points, with its gradient.
//  * registerPoints: a translation only (roll, pitch and yaw come from the
//    attitude reference, which GPS does not feed). A coarse search over the
//    offsets the drift may have reached, then Gauss-Newton with Huber weights.
//    Its covariance comes from the matched points' information plus a weak
//    prior, so a direction the scene does not constrain (long parallel walls,
//    open ground seen by a horizontal scan) keeps the prior's sigma: the fix
//    states what it cannot see instead of guessing it.
//  * PositionFixer: the window of end points and the cached field around them;
//    the reference is whatever the caller hands it (the shared map frozen when
//    the nav was last GOOD, a prior survey), never the cells written from the
//    sweeps being registered (the feedback §9.2 warns of).
//  * FixFusion: the nav source's side: a correction added to the drifting
//    estimate, modelled as a random walk at the drift's rate, updated by each
//    fix (gated by its Mahalanobis distance), faded out when GPS is back.
//
// Pure: std and Eigen. NED metres, ns.
#pragma once

#include "helimap/core/geometry.hpp"
#include "helimap/core/kd_tree.hpp"

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

namespace helimap::core {

struct DistanceFieldOptions {
  double cell_m = 0.25;         // grid spacing
  double truncation_m = 2.0;    // distances beyond this read as this
  int32_t occupied_above = 0;   // a leaf is occupied when its value is above this
  size_t max_cells = 8u << 20;  // refuse a region needing more grid points than this
  void validate() const;
};

// A surface element of the reference: an occupied cell's centre and, where
// the occupied cells around it lie in a plane, that plane (through their
// mean, which puts a surface between two layers of cells where it is).
struct Surfel {
  Vec3 centre = Vec3::Zero();
  Vec3 point = Vec3::Zero();   // on the plane
  Vec3 normal = Vec3::Zero();  // unit; zero where the cells around do not make a plane (an edge, a pole)
};

class DistanceField {
 public:
  DistanceField() = default;
  // The distance to the nearest occupied leaf of `map` that meets `region`
  // grown by the truncation (so a point near the region's border still sees a
  // wall just outside it). Throws std::invalid_argument for a bad region or
  // one needing more than max_cells grid points.
  static DistanceField build(const KdTree& map, const Box& region, const DistanceFieldOptions& o);
  // The same from the centres of occupied cells given directly (tests,
  // tools); cell_m is their spacing (what the normals are fitted over).
  static DistanceField fromCentres(std::span<const Vec3> centres, const Box& region, const DistanceFieldOptions& o,
                                   double cell_m = 0.5);

  // Distance at p (truncation outside the region) and, when grad is given,
  // its gradient (zero outside).
  [[nodiscard]] double at(const Vec3& p, Vec3* grad = nullptr) const;
  // The nearest grid point's distance (coarse search).
  [[nodiscard]] double nearest(const Vec3& p) const;
  // The surface element nearest to p's grid point; null when none is within the truncation.
  [[nodiscard]] const Surfel* nearestSurfel(const Vec3& p) const;
  [[nodiscard]] const Box& region() const { return region_; }
  [[nodiscard]] size_t seeds() const { return surfels_.size(); }
  [[nodiscard]] size_t planarSeeds() const { return planar_; }
  [[nodiscard]] const std::vector<Surfel>& surfels() const { return surfels_; }
  [[nodiscard]] bool empty() const { return dist_.empty(); }
  [[nodiscard]] double truncation() const { return opt_.truncation_m; }
  [[nodiscard]] size_t cells() const { return dist_.size(); }

 private:
  static DistanceField make(std::span<const Vec3> centres, const Box& region, const DistanceFieldOptions& o,
                            double cell_m, const std::function<Vec3(const Vec3&)>& free_side);
  void transform();
  void fitNormals(double cell_m, const std::function<Vec3(const Vec3&)>& free_side);
  [[nodiscard]] bool gridIndex(const Vec3& p, size_t& index) const;
  DistanceFieldOptions opt_;
  Box region_;
  Vec3 origin_ = Vec3::Zero();  // grid point (0,0,0)
  Idx3 n_{0, 0, 0};
  std::vector<float> dist_;     // x fastest
  std::vector<int32_t> owner_;  // the nearest surfel of each grid point (-1: none)
  std::vector<Surfel> surfels_;
  size_t planar_ = 0;
};

enum class FixStatus : uint8_t {
  kOk = 0,
  kTooFewPoints = 1,   // fewer usable end points than min_points
  kEmptyMap = 2,       // the reference has nothing occupied near them
  kTooFewInliers = 3,  // the points do not lie on the map (another place, a changed scene)
  kDegenerate = 4,     // the scene does not constrain the horizontal position well enough
  kAmbiguous = 5,      // another offset, far from the best, fits almost as well
};
std::string_view toString(FixStatus s);

struct RegistrationOptions {
  double max_offset_m = 3.0;       // horizontal search radius (what the drift may have reached)
  double max_offset_down_m = 1.0;  // vertical
  double coarse_step_m = 0.5;
  double inlier_m = 0.5;  // an end point closer than this to the map's surface, after the fix, fits
  double min_inlier_ratio = 0.6;
  size_t min_points = 40;
  size_t max_points = 1500;  // a larger window is subsampled evenly
  int max_iterations = 15;
  double prior_sigma_m = 3.0;  // the weak prior on the offset (no information: this sigma)
  double point_sigma_m =
      0.15;  // an end point's distance from its cell's plane (noise, and where in the cell the surface is)
  double independent_cell_m = 1.0;  // end points in one cell of this size count as one (they share its error)
  double min_facing_cells = 3;      // a horizontal direction is known when this many cells face along it
                                    // (each counted by the squared cosine of its normal with it)
  double max_sigma_m = 0.5;         // degenerate when the horizontal sigma exceeds this
  double ambiguity_ratio =
      1.05;  // ambiguous when another local minimum 4 sigma away costs less than this times the best
  void validate() const;
};

struct FixResult {
  FixStatus status = FixStatus::kTooFewPoints;
  Vec3 offset = Vec3::Zero();  // add this to the positions the points were placed with
  Mat3 covariance = Mat3::Identity();
  size_t points = 0;           // used (after subsampling, finite)
  size_t rejected_points = 0;  // non-finite
  size_t inliers = 0;
  double inlier_ratio = 0;
  double rms_m = 0;               // of the inliers, after the fit
  double horizontal_sigma_m = 0;  // the larger horizontal axis of the covariance
  int iterations = 0;
};

// predicted: the offset expected (the nav source's current correction): the
// search is centred on it and the prior pulls towards it.
FixResult registerPoints(const DistanceField& field, std::span<const Vec3> points, const RegistrationOptions& o,
                         const Vec3& predicted = Vec3::Zero());

// The world end point of a range sample: body pose, then the sensor's mount,
// the beam at (azimuth about sensor z, elevation towards sensor z) and range.
Vec3 sampleEndPoint(const Pose& body, const Pose& mount, double azimuth_rad, double elevation_rad, double range_m);

struct PositionFixerOptions {
  DistanceFieldOptions field;
  RegistrationOptions registration;
  double window_s = 1.0;         // the end points of this last time are registered (two passes of the sweep)
  double field_margin_m = 12.0;  // the field covers this much beyond what the window needs (fewer rebuilds)
  void validate() const;
};

class PositionFixer {
 public:
  explicit PositionFixer(const PositionFixerOptions& o);
  // The map to register against (kept; the caller freezes it: it must not
  // hold cells written from the points being registered). Null: none.
  void setReference(std::shared_ptr<const KdTree> map, uint64_t version);
  [[nodiscard]] bool hasReference() const { return map_ != nullptr; }
  [[nodiscard]] uint64_t referenceVersion() const { return version_; }
  // An end point (a return), placed with the raw nav estimate (the published
  // pose less the fix correction it carries: NavState.fix_correction_ned_m).
  // False (and ignored) when non-finite or older than the newest by more than the window.
  bool addPoint(int64_t stamp_ns, const Vec3& p);
  void clearPoints() { points_.clear(); }
  [[nodiscard]] size_t pendingPoints() const { return points_.size(); }
  // Registers the end points of the window ending at the newest one. Stamp:
  // their mean stamp (what the offset refers to). nullopt without a reference.
  struct Fix {
    FixResult result;
    int64_t stamp_ns = 0;
    bool field_rebuilt = false;
  };
  std::optional<Fix> fix(const Vec3& predicted = Vec3::Zero());
  [[nodiscard]] uint64_t fieldBuilds() const { return builds_; }

 private:
  PositionFixerOptions opt_;
  std::shared_ptr<const KdTree> map_;
  uint64_t version_ = 0;
  DistanceField field_;
  bool field_valid_ = false;
  uint64_t builds_ = 0;
  struct Stamped {
    int64_t stamp_ns;
    Vec3 p;
  };
  std::deque<Stamped> points_;
  std::vector<Vec3> scratch_;
};

struct FixFusionOptions {
  double drift_rate_mps = 0.3;        // the estimate's horizontal random walk while degraded, m per root second
  double drift_rate_down_mps = 0.06;  // vertical
  double gate_sigma = 4.0;            // a fix further than this (Mahalanobis) from the prediction is refused
  double release_s = 2.0;             // GPS back: the correction fades out over this time
  double max_fix_age_s = 3.0;         // a fix older than this (against the newest estimate) is refused
  double max_fix_sigma_m = 0.5;       // a fix's directions less certain than this are not fused (none left: refused)
  void validate() const;
};

enum class FuseResult : uint8_t { kFused, kGated, kTooOld, kNotDegraded, kBadFix };
std::string_view toString(FuseResult r);

class FixFusion {
 public:
  explicit FixFusion(const FixFusionOptions& o) : opt_(o) {}
  struct Corrected {
    Vec3 position;
    double sigma_m;  // 1-sigma horizontal, as NavState.position_sigma_m
  };
  // Each estimate in stamp order (an older one is passed through unchanged):
  // the estimate's position plus the correction at its stamp. While degraded
  // the correction's uncertainty grows at the drift rate; while GOOD the
  // correction fades out over release_s.
  Corrected correct(int64_t stamp_ns, const Vec3& estimate, double estimate_sigma_m, bool degraded);
  // A fix: `offset` (with `covariance`) is what the raw estimate (before
  // this correction: NavState's position less its fix correction) was off by
  // around `stamp_ns`. The fixes are made in the raw estimate's frame, so a
  // window of sweeps is placed consistently however the correction moved.
  FuseResult fuse(int64_t stamp_ns, const Vec3& offset, const Mat3& covariance);
  [[nodiscard]] const Vec3& correction() const { return x_; }
  [[nodiscard]] const Mat3& covariance() const { return p_; }
  [[nodiscard]] bool degraded() const { return degraded_; }
  [[nodiscard]] uint64_t fused() const { return fused_; }

 private:
  FixFusionOptions opt_;
  Vec3 x_ = Vec3::Zero();  // the correction
  Mat3 p_ = Mat3::Zero();  // its covariance
  int64_t last_ns_ = 0;
  bool have_last_ = false;
  bool degraded_ = false;
  uint64_t fused_ = 0;
  double raw_var_ = 0;             // the drift variance the raw estimate has, as this filter models it
  bool fused_in_dropout_ = false;  // a fix was fused since the correction was last zero
};

}  // namespace helimap::core

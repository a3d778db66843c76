// The local map: a 3D certainty grid of cubic cells in NED that follows the
// sensor in whole-cell steps (thesis chapter 6, appendix C.2-C.9).
//
// Storage is a ring buffer: a cell with global lattice index g lives at
// (g mod dims); moving the grid clears only the slabs that enter it, so a move
// costs O(slab) whatever the grid's volume (the thesis copies every cell twice).
//
// Values are 16-bit integers (the thesis' `shortint` cell, §6.2.3: 2 bytes
// where a float takes 4), held with the cell's flag byte in one 4-byte word, so
// a visit touches one cache line; 0 means "no information" (unknown) in both
// update rules.
//  * UpdateRule::Thesis  — integer hit_points / miss_points added per visit,
//    without bound but the int16 range (saturates at -32768 / +32767 instead
//    of overflowing).
//  * UpdateRule::Clamped — milli-log-odds (1000 * ln(p/(1-p))) with OctoMap's
//    defaults (prob_hit 0.7 -> +847, prob_miss 0.4 -> -405, clamping 0.12/0.97 ->
//    -1992/+3476), so an obstacle that moves away is forgotten after a bounded
//    number of misses. ClampedMode::kVisit (default): every visit counts; a
//    pass by how far beyond the cell its beam ended (going on, or ending just
//    behind: a whole miss; ending near, a beam grazing the same surface: a
//    share of one); an end point counts once a second one lands in or next to
//    its cell (or it lands next to an obstacle). ClampedMode::kBatch: one
//    update per cell per batch, an end point winning over the batch's passes
//    that end near it (docs/accuracy.md).
//
// Frames and units: world NED metres; grid coordinates are cell indices from
// the grid's minimum corner. Thread safety: none (one writer).
#pragma once

#include "helimap/core/geometry.hpp"

#include <algorithm>
#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <span>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace helimap::core {

enum class Traversal {
  kBresenham,  // thesis appendix C.8 (3D Bresenham; visits max(|d|)+1 cells)
  kExact,      // Amanatides & Woo (1987): every cell the segment crosses
};
enum class UpdateRule { kThesis, kClamped };
// How the clamped rule counts a batch's visits of a cell (docs/accuracy.md).
enum class ClampedMode {
  kBatch,  // one update per cell per batch: an end point wins over passes that end near it (insertPointCloud-like)
  kVisit,  // every visit counts, a pass weighted by how far beyond the cell its own beam ended; hits confirmed
};

struct ClampedParams {
  // Defaults: OctoMap's prob_hit 0.7, prob_miss 0.4, clamping_thres_min 0.1192,
  // clamping_thres_max 0.971 (OccupancyOcTreeBase), in milli-log-odds.
  int32_t hit = 847;
  int32_t miss = -405;
  int32_t min = -1992;
  int32_t max = 3476;
  // A pass "goes on" when it leaves the cell more than pass_through_m before
  // its own end (a ray with no end, a miss, always does): kBatch, it clears a
  // batch's end point in the cell; kVisit, it counts a whole miss. A pass that
  // ends nearer (a beam grazing the same surface, range noise) leaves a
  // batch's hit standing (kBatch) or counts near_weight of a miss (kVisit).
  // Negative: no pass goes on (kBatch: the end point always wins).
  double pass_through_m = 4.0;
  // A pass that leaves the cell less than this before its own end (the
  // surface is just behind the cell, within the end point's uncertainty)
  // beats a lone hit (kBatch) or counts behind_weight of a miss (kVisit):
  // the end points near a surface are split between
  // the cell holding it and the one in front of it, and the majority wins.
  double end_uncertainty_m = 0.15;
  ClampedMode mode = ClampedMode::kVisit;
  // kVisit: a pass ending near (between end_uncertainty_m and pass_through_m
  // beyond the cell: a beam grazing the same surface, or the cell in front of
  // it) counts this share of a miss; one ending just behind the cell, this
  // share; one going on (and a ray without a return), a whole miss.
  double near_weight = 0.05;
  double behind_weight = 1.0;
  // kVisit: an end point becomes evidence only once it is confirmed: by a
  // second end point in its cell or a neighbouring one (26-neighbourhood)
  // within confirm_s (seconds of the clock setTime() gives), or by landing
  // next to a cell already occupied. A lone return (a spurious one in open
  // space) is dropped. 0: every end point counts at once.
  double confirm_s = 1.0;
  // kVisit: a ray without a return clears up to the first cell it meets that
  // is occupied, which counts the miss, and no further: a beam that sent
  // nothing back may have ended on a dark or glancing surface, so it is no
  // evidence behind one (false: it clears to the sensor's reach, as OctoMap).
  bool miss_stops_at_obstacle = true;
};

struct LocalMapOptions {
  Idx3 dims{80, 80, 12};                   // cells along x (north), y (east), z (down)
  double cell_size_m = 0.5;                // cube edge
  Vec3 desired_offset_m{20.0, 20.0, 3.0};  // desired sensor position from the grid's min corner
  double max_deviation_m = 1.0;            // move when the sensor strays this far (thesis §6.3)
  Traversal traversal = Traversal::kExact;
  UpdateRule rule = UpdateRule::kClamped;
  int32_t hit_points = 3;  // thesis rule (appendix D.3 defaults)
  int32_t miss_points = -1;
  ClampedParams clamped;
  // true: the grid's corners lie on multiples of cell_size_m (cells line up with
  // the global map and across vehicles). false: the thesis' origin, placed at
  // sensor - offset on the first update (appendix C.3).
  bool lattice_aligned = true;
  // Reproduce the thesis' quirks exactly (config/thesis.yaml): start cell
  // ROUND((offset - 0.5) / cell) taken before the move, endpoint clipping by
  // appendix C.6 (Cohen-Sutherland variant). Only with Traversal::kBresenham.
  bool thesis_compat = false;

  void validate() const;  // throws std::invalid_argument naming the field
};

// What the sensor can measure; used to accept or reject samples.
struct SensorLimits {
  double min_range_m = 0.5;
  double max_range_m = 19.8;       // 65 ft overcast (thesis §2.2.1)
  double min_azimuth_rad = -1.40;  // ±80° field of view, with margin
  double max_azimuth_rad = 1.40;
  double min_elevation_rad = -1.58;
  double max_elevation_rad = 1.58;
};

// One range sample with the sensor's pose (world) at the sample's own stamp.
struct SensorSample {
  Pose sensor_pose;          // sensor frame -> NED (body pose composed with the mount)
  double azimuth_rad = 0;    // about sensor z from sensor x, + to starboard
  double elevation_rad = 0;  // + towards sensor z (down)
  double range_m = 0;
  bool no_return = false;  // the sensor reported no return (a miss)
};

enum class SampleResult : uint8_t {
  kHit,
  kMiss,
  kRejectedNonFinite,
  kRejectedRangeLow,
  kRejectedAngle,
  kOutsideGrid,  // valid, but the ray does not touch the grid
};
const char* toString(SampleResult r);

struct LocalMapStats {
  uint64_t hits = 0, misses = 0, rejected_non_finite = 0, rejected_range_low = 0, rejected_angle = 0, outside_grid = 0,
           cell_visits = 0, moves = 0, cells_evicted = 0;
  uint64_t hits_confirmed = 0;    // kVisit with confirm_s: end points applied after a second one confirmed them
  uint64_t hits_unconfirmed = 0;  // ... dropped: no second end point near them within confirm_s (or left the grid)
};

// A box of equal-valued cells in grid indices [lo, hi) with its value.
struct CellBox {
  Idx3 lo;
  Idx3 hi;
  int32_t value;
};

// A segment for LocalMap::insertSegments (world coordinates).
struct RaySegment {
  Vec3 origin;
  Vec3 end;
  bool hit;
};

class LocalMap {
 public:
  explicit LocalMap(const LocalMapOptions& options);
  LocalMap(const LocalMap&) = delete;
  LocalMap& operator=(const LocalMap&) = delete;
  LocalMap(LocalMap&&) = default;
  LocalMap& operator=(LocalMap&&) = default;

  // Called for each non-zero cell leaving the grid (world box, value, whether
  // it changed since clearChanged()) before it is cleared, and for each cell
  // entering it (world box) to give its a-priori value (return 0 for none).
  // A-priori values go to the prior layer (prior(), fused()), never into the
  // cell's own evidence (at()): what the map hands on and exports is only what
  // its own sensor observed, so shared knowledge read back is never counted
  // twice.
  using EvictFn = std::function<void(const Box&, int32_t, bool changed)>;
  using SeedFn = std::function<int32_t(const Box&)>;

  // Places the grid around the sensor on the first call; later moves it in
  // whole cells when the sensor is max_deviation_m or more from the desired
  // offset (appendix C.5). Returns true when it moved. Non-finite -> no-op, false.
  bool follow(const Vec3& sensor_position, const EvictFn& evict = {}, const SeedFn& seed = {});

  // Integrates samples: each sample's own sensor pose. In the clamped batch
  // mode the batch is one update (each cell changes at most once).
  // Results are written to `results` when given (same size as samples).
  void integrate(std::span<const SensorSample> samples, const SensorLimits& limits,
                 std::span<SampleResult> results = {});
  // Low level: one segment from `origin` to `end` (world); hit marks the end
  // cell occupied (kVisit: once confirmed). Part of the current batch in the
  // clamped batch mode.
  void insertSegment(const Vec3& origin, const Vec3& end, bool hit);
  // The same for many segments, in order: inside a batch, the same result as insertSegment on each
  // in turn; outside one, the segments are one batch (the clamped batch mode). Exact walks are
  // stepped several rays at a time (SIMD where the processor has it).
  void insertSegments(std::span<const RaySegment> segments);
  // How many rays the exact walk steps at once on this processor (8: AVX-512, 4: AVX2, 1), and a way
  // to force fewer for tests and benchmarks (-1: the walk in one pass, one ray at a time, as before
  // the two passes; 0: back to the processor's best). The result never depends on it.
  static int walkLanes();
  static void forceWalkLanes(int lanes);
  void beginBatch();
  void endBatch();
  // Scales the clamped rule's updates (hit and miss, at least 1 each) until
  // set back to 1: samples on an uncertain pose count for less, and their
  // hits only strengthen cells already occupied (an uncertain pose never
  // places a new obstacle). The thesis rule ignores it.
  void setWeight(double w);
  // The clock that confirm_s is measured on (seconds; any origin, not
  // decreasing). Unconfirmed end points older than confirm_s are dropped here.
  void setTime(double t_s);
  // End points waiting for a second one (kVisit with confirm_s).
  [[nodiscard]] size_t pendingHits() const { return pending_seq_.size(); }

  // Reinitializes with new dimensions / cell size / offsets (thesis
  // `reinitialize`); clears every cell and the placement.
  void reinitialize(const LocalMapOptions& options);

  [[nodiscard]] const LocalMapOptions& options() const { return opt_; }
  [[nodiscard]] bool placed() const { return placed_; }
  // World position of the grid's minimum corner.
  [[nodiscard]] Vec3 origin() const;
  [[nodiscard]] Idx3 originIndex() const { return origin_idx_; }
  // Sensor offset in the grid (the thesis' x_offset, y_offset, z_offset), m.
  [[nodiscard]] Vec3 sensorOffset() const { return offset_; }
  // Own evidence at grid index (0 <= idx < dims).
  [[nodiscard]] int32_t at(const Idx3& grid_idx) const { return cell_[storageIndex(grid_idx)].value; }
  // The a-priori value (read back from the shared map or a prior map file).
  [[nodiscard]] int32_t prior(const Idx3& grid_idx) const { return prior_[storageIndex(grid_idx)]; }
  // What the vehicle knows: its own evidence where its sensor observed the
  // cell since it entered the window, else the prior.
  [[nodiscard]] int32_t fused(const Idx3& grid_idx) const {
    const size_t s = storageIndex(grid_idx);
    return (cell_[s].flags & kObserved) ? cell_[s].value : prior_[s];
  }
  // Sets the prior of every cell of the window inside `world` (a changed leaf
  // of the shared map). Returns the cells set.
  size_t setPrior(const Box& world, int32_t value);
  // Sets a cell's own evidence (tests and tools), held to the int16 range.
  void set(const Idx3& grid_idx, int32_t value) {
    cell_[storageIndex(grid_idx)].value = static_cast<int16_t>(std::clamp<int32_t>(value, kCellMin, kCellMax));
  }
  // The range a cell holds (int16).
  static constexpr int32_t kCellMin = std::numeric_limits<int16_t>::min();
  static constexpr int32_t kCellMax = std::numeric_limits<int16_t>::max();
  // Value at a world point; nullopt outside the grid.
  [[nodiscard]] std::optional<int32_t> valueAt(const Vec3& p) const;
  [[nodiscard]] Box cellBox(const Idx3& grid_idx) const;
  [[nodiscard]] const LocalMapStats& stats() const { return stats_; }
  [[nodiscard]] size_t cellCount() const { return cell_.size(); }
  [[nodiscard]] size_t memoryBytes() const;
  // Calls f(grid_idx, value) for every non-zero cell.
  void forEachKnown(const std::function<void(const Idx3&, int32_t)>& f) const;
  // Local conglomeration (thesis §9.1.2): the non-zero cells as boxes of cells
  // whose values are within `tolerance` of the box's first cell, grown greedily
  // along z, then y, then x. Each box's value is the rounded mean of its cells.
  // only_observed: skip cells seeded a priori and not observed since.
  // only_changed: only the cells whose value changed since clearChanged()
  // (what a Set-mode consumer needs; the thesis re-sent the whole window).
  [[nodiscard]] std::vector<CellBox> conglomerate(int32_t tolerance, bool only_observed = false,
                                                  bool only_changed = false) const;
  void clearChanged();
  // Calls f(grid index) for every cell changed since clearChanged() still in the grid.
  void forEachChanged(const std::function<void(const Idx3&)>& f) const;
  [[nodiscard]] Box toWorld(const CellBox& b) const;
  // Whether the cell was observed by this map's sensor since it entered.
  [[nodiscard]] bool observed(const Idx3& grid_idx) const {
    return (cell_[storageIndex(grid_idx)].flags & kObserved) != 0;
  }

  [[nodiscard]] size_t storageIndex(const Idx3& grid_idx) const;

 private:
  void place(const Vec3& sensor_position);
  void shiftAxis(int axis, int delta, const EvictFn& evict, const SeedFn& seed);
  void applyMiss(size_t s);
  void applyHit(size_t s);
  // The exact walk in two passes, a group of rays at a time (local_map.cpp). queueExact takes a
  // segment (world) and returns false when it misses the grid (counted, nothing queued); the group is
  // walked and applied when full and by flushExact, which every caller runs before it returns.
  struct ExactRay {
    Vec3 a, b;      // grid coordinates
    double t0, t1;  // the part of a -> b inside the grid
    double near_t, behind_t;
    bool hit;
  };
  struct WalkCells;
  bool queueExact(const Vec3& wa, const Vec3& wb, bool hit);
  void flushExact();
  void applyExact(const ExactRay& r, const WalkCells& w, const uint32_t* idx, size_t stride);
  template <bool kStop>
  size_t applyVisit(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride);
  size_t applyBatch(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride);
  size_t applyThesis(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride);
  void traceBresenham(const Vec3& a, const Vec3& b, bool hit);
  void traceThesis(const Vec3& sensor_offset_before, const Vec3& dir, double range, bool clip);
  struct Cell;
  static void markBatch(Cell* cells, uint32_t* touched, size_t& tn, uint32_t s, uint8_t bit);
  void visitFree(size_t s);
  void visitHit(size_t s, int x, int y, int z);
  void confirmHit(uint32_t s, int cx, int cy, int cz);
  void setMissWeights();
  // markChanged on plain pointers and a local count (the walks keep them in registers)
  static void markListed(Cell* cells, uint32_t* list, size_t& n, uint32_t s, uint8_t keep) {
    const uint8_t f = cells[s].flags;
    list[n] = s;
    n += (f & kListed) == 0;
    cells[s].flags = static_cast<uint8_t>((f & keep) | kObserved | kChanged | kListed);
  }
  // Branch-free: the index is always written, kept only when the cell was not listed yet (the list
  // has room for one entry per cell and that extra write).
  void markChanged(size_t s) {
    markListed(cell_.data(), changed_list_.data(), changed_n_, static_cast<uint32_t>(s), keep_);
  }
  void rebuildOffsets();

  // Per-cell flag bits (the cell's flag byte, beside its value: the batch
  // marks of the clamped rule live in the same byte as the observed/changed
  // bits, so a traversal touches one word per cell and no extra cache line).
  static constexpr uint8_t kObserved = 1;       // observed since entering the grid
  static constexpr uint8_t kChanged = 2;        // changed since clearChanged()
  static constexpr uint8_t kBatchFree = 4;      // clamped rule: crossed in this batch
  static constexpr uint8_t kBatchHit = 8;       // clamped rule: an end point in this batch (wins)
  static constexpr uint8_t kListed = 16;        // in changed_list_ (kept when the cell leaves: listed once at most)
  static constexpr uint8_t kBatchThrough = 32;  // clamped rule: passed by a ray going on (beats a lone hit)
  static constexpr uint8_t kBatchHit2 = 64;     // clamped rule: a second end point in this batch
  static constexpr uint8_t kBatchBehind = 128;  // clamped rule: passed by a ray ending just behind the cell
  static constexpr uint8_t kPending = 64;       // kVisit: an unconfirmed end point (the batch bits are unused there)

  LocalMapOptions opt_;
  // One cell: its flag bits (above) and its own evidence in one 4-byte word.
  struct Cell {
    uint8_t flags;
    uint8_t spare;
    int16_t value;
  };
  static_assert(sizeof(Cell) == 4);
  std::vector<Cell> cell_;
  std::vector<int32_t> prior_;     // a-priori layer, same layout (int32: the shared map's sums)
  std::vector<uint32_t> touched_;  // clamped rule: storage indices touched in this batch (<= one per cell)
  size_t touched_n_ = 0;
  bool prior_used_ = false;             // a prior was ever set (else the prior layer is all zero and a move skips it)
  std::vector<int32_t> soff_[3];        // storage offset of grid coordinate i along each axis (ring position * stride)
  std::vector<ExactRay> exact_q_;       // the group being gathered (at most 8)
  std::vector<uint32_t> walk_idx_;      // the first pass' cells: (steps + 1) x lanes storage indices
  std::vector<uint32_t> changed_list_;  // [0, changed_n_): storage indices listed (kListed); those with kChanged are
  size_t changed_n_ = 0;                // reported
  bool in_batch_ = false;
  bool placed_ = false;
  Vec3 anchor_ = Vec3::Zero();  // world position of lattice index (0,0,0)
  Idx3 origin_idx_{0, 0, 0};    // lattice index of the grid's min corner
  Vec3 offset_ = Vec3::Zero();  // sensor offset in the grid (m)
  Vec3 offset_before_move_ = Vec3::Zero();
  LocalMapStats stats_;
  int32_t hit_ = 0, miss_ = 0;            // the clamped updates at the current weight
  bool weighted_ = false;                 // weight < 1: hits only strengthen obstacles already there
  int32_t visit_miss_[4] = {0, 0, 0, 0};  // kVisit: the update of a pass by kind (near, through, behind, through)
  struct Pending {
    uint32_t storage;
    Idx3 lattice;  // the cell's lattice index: entries of cells that left the grid are dropped at the move
    double t_s;
    uint64_t seq;  // the entry is live while pending_seq_[storage] is this (a later one of the cell replaces it)
  };
  std::deque<Pending> pending_;  // kVisit: unconfirmed end points, oldest first (stale entries skipped)
  std::unordered_map<uint32_t, uint64_t> pending_seq_;  // storage -> seq of its live entry (one per cell)
  uint64_t next_seq_ = 0;
  void dropPending(uint32_t s);  // the live entry of cell s, if any, no longer waits (flag cleared)
  [[nodiscard]] bool livePending(const Pending& p) const {
    const auto it = pending_seq_.find(p.storage);
    return it != pending_seq_.end() && it->second == p.seq;
  }
  double now_s_ = 0;
  uint8_t keep_ = 0;  // flag bits an update keeps (kVisit: kPending; kBatch: none, the update clears the batch marks)
  static constexpr size_t kMaxPending = size_t(1) << 16;
};

}  // namespace helimap::core

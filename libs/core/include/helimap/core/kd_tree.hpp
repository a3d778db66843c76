// The global map: a world-frame kd-tree (thesis chapter 7, appendix C.10-C.16).
//
//  * Root box given at construction; a node is split in half along its longest
//    axis (or the FlatZ policy), child 0 on the negative side; no split below
//    2 * min_cell_size_m (appendix C.13), so leaves are in [min, 2 min).
//  * addBox follows global_map_add_cell (C.14): the same-size rule with the
//    cube-root-of-one-half tolerance, marking every descendant leaf, cutting the
//    incoming box at the split plane. Departure: the thesis tests x1 three times
//    where it means x1, y1, z1; we test all three axes (docs/thesis-departures.md;
//    CoverTest::kThesisX1 is the thesis' test).
//  * Values: AddMode::kAdd adds (the thesis: occupancy sums), kSet replaces
//    (the local map is authoritative where it looks; no double counting).
//  * Parents keep the mean (or max) of their children, so a coarse view can be
//    read at any depth (§9.1.2).
//  * Conglomeration (C.15) is incremental: only subtrees changed since the last
//    pass are visited. Tolerance 0 is exact.
//  * The root grows when a box lies outside it, by doubling along a fixed cycle
//    of axis/direction steps, so any two trees built from the same options
//    share one lattice (their leaves line up, whatever was added first).
//  * Storage: an index-based node pool, 16 bytes per node; children are
//    allocated in pairs; boxes are derived during descent, not stored.
//
// Frame: NED metres. Thread safety: none; callers serialise (the merger's
// arbiter does). Limits: coordinates within ±1e7 m; at most 2^31 nodes.
#pragma once

#include "helimap/core/geometry.hpp"

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <vector>

namespace helimap::core {

enum class SplitPolicy { kLongestAxis, kFlatZ };
enum class ParentValue { kMean, kMax };
enum class AddMode { kAdd, kSet };
// The same-size test of appendix C.14: all six faces (default), or the
// thesis' code as printed, which tests x1 three times (y1 and z1 never).
enum class CoverTest { kAllAxes, kThesisX1 };
// What the two children of a split leaf start with: the leaf's value
// (default: a split changes no value), or init_value (appendix C.13: what a
// conglomerated leaf held is lost when it is split again).
enum class SplitChildren { kInherit, kInitValue };
// A box the root cannot hold (grow off, or past the world limit): rejected
// and counted (default), or the thesis' recursion run on it anyway, which
// marks the root's border cells nearest to its parts outside (C.14 case 1,
// "assumed away").
enum class OutsideBoxes { kReject, kMarkBorder };

struct KdTreeOptions {
  // Thesis appendix D.4: ±300 ft x ±300 ft x (-60 ft .. 5 ft), in metres.
  Box initial_box{Vec3(-91.44, -91.44, -18.288), Vec3(91.44, 91.44, 1.524)};
  double min_cell_size_m = 0.5;
  int32_t merge_tolerance = 0;
  // false: never conglomerate an occupied (> 0) with a free (< 0) or unknown
  // sibling, whatever the tolerance (a tolerance may not erase an obstacle).
  // true: the thesis' rule (appendix C.15), tolerance only.
  bool merge_across_sign = true;
  int32_t init_value = 0;
  AddMode add_mode = AddMode::kSet;
  ParentValue parent_value = ParentValue::kMean;
  SplitPolicy split_policy = SplitPolicy::kLongestAxis;
  double flat_z_weight = 4.0;  // FlatZ: z competes as if it were this many times longer
  bool grow = true;            // grow the root for boxes outside it
  // The thesis' behaviour where helimap departs from it (config/thesis.yaml
  // selects all three; docs/thesis-departures.md).
  CoverTest cover_test = CoverTest::kAllAxes;
  SplitChildren split_children = SplitChildren::kInherit;
  OutsideBoxes outside = OutsideBoxes::kReject;

  void validate() const;
};

struct Leaf {
  Box box;
  int32_t value;
};

// A box with the value to add or set over it (KdTree::addBoxes).
struct ValuedBox {
  Box box;
  int32_t value;
};

struct BoxStats {
  int32_t min = 0, max = 0;
  double mean = 0;
  double covered_volume = 0;  // volume of the query box inside the tree
  size_t leaves = 0;
};

struct RayHit {
  double distance_m;  // along the (unit) direction from the origin to the leaf's entry
  Leaf leaf;
};

class KdTree {
 public:
  struct Node {
    int32_t value;     // leaf: occupancy; parent: mean/max of children
    uint32_t child;    // index of child 0 (child 1 = child + 1); unused for leaves
    uint32_t version;  // last version in which this subtree changed
    uint8_t axis;      // 0,1,2 split axis; 3 leaf
    uint8_t pad[3];
  };
  static_assert(sizeof(Node) == 16, "node must stay 16 bytes");
  static constexpr uint8_t kLeaf = 3;

  // The node pool: chunks of 4096 nodes (64 KiB), so growing never copies the
  // tree and the slack is at most one chunk (a vector's doubling would waste
  // up to half).
  class NodePool {
   public:
    static constexpr size_t kChunkBits = 12, kChunk = size_t(1) << kChunkBits;
    NodePool() = default;
    NodePool(const NodePool& o) : size_(o.size_) {
      for (const auto& c : o.chunks_) {
        chunks_.push_back(std::make_unique<Node[]>(kChunk));
        std::copy(c.get(), c.get() + kChunk, chunks_.back().get());
      }
    }
    NodePool& operator=(const NodePool& o) {
      if (this != &o) {
        NodePool t(o);
        swap(t);
      }
      return *this;
    }
    NodePool(NodePool&&) noexcept = default;
    NodePool& operator=(NodePool&&) noexcept = default;
    Node& operator[](size_t i) { return chunks_[i >> kChunkBits][i & (kChunk - 1)]; }
    const Node& operator[](size_t i) const { return chunks_[i >> kChunkBits][i & (kChunk - 1)]; }
    [[nodiscard]] size_t size() const { return size_; }
    [[nodiscard]] size_t capacity() const { return chunks_.size() * kChunk; }
    void push_back(const Node& n) {
      if (size_ == capacity()) chunks_.push_back(std::make_unique<Node[]>(kChunk));
      (*this)[size_++] = n;
    }
    void growBy(size_t n) {
      for (size_t i = 0; i < n; ++i) push_back(Node{});
    }
    void clear() {
      chunks_.clear();
      size_ = 0;
    }
    void swap(NodePool& o) noexcept {
      chunks_.swap(o.chunks_);
      std::swap(size_, o.size_);
    }
    [[nodiscard]] size_t memoryBytes() const {
      return capacity() * sizeof(Node) + chunks_.capacity() * sizeof(std::unique_ptr<Node[]>);
    }

   private:
    std::vector<std::unique_ptr<Node[]>> chunks_;
    size_t size_ = 0;
  };

  explicit KdTree(const KdTreeOptions& options);

  // Adds (kAdd) or sets (kSet) `value` over `box` (appendix C.14). Returns false
  // when the box is invalid (non-finite, empty) or outside the representable
  // world; such boxes are counted in rejectedBoxes(), never clipped silently.
  // A box partly outside a root that cannot grow is rejected too, unless
  // `outside` is kMarkBorder (then applied as the thesis does; counted in
  // outsideBoxes()).
  bool addBox(const Box& box, int32_t value);
  bool addBox(const Box& box, int32_t value, AddMode mode);
  // Adds (sets) each box in turn, as many addBox calls would, in one descent:
  // the boxes are partitioned at each node on the way down, so a node shared by
  // many boxes is visited (and its parent value refreshed) once, not once per
  // box. The result is that of the calls in the same order (later boxes win
  // where they overlap in kSet), with one version for the whole span. Returns
  // how many boxes were taken; the others are rejected as addBox would.
  size_t addBoxes(std::span<const ValuedBox> boxes);
  size_t addBoxes(std::span<const ValuedBox> boxes, AddMode mode);
  // Conglomeration pass (C.15) over the subtrees changed since the last pass.
  // Returns the number of merges.
  size_t conglomerate();
  // Full pass, as the thesis does (for measurements).
  size_t conglomerateFull();
  // Rebuilds the node pool without the freed pairs and gives the slack back
  // (values and versions kept). conglomerate() calls it when more than an
  // eighth of the pool is free.
  void compact();

  // ---- queries (NED metres) ----
  // Leaf containing p; nullopt outside the root.
  [[nodiscard]] std::optional<Leaf> leafAt(const Vec3& p) const;
  // min / max / volume-weighted mean of the leaves over `box` (parts inside).
  [[nodiscard]] std::optional<BoxStats> statsInBox(const Box& box) const;
  // Calls f(leaf) for each leaf intersecting `box` (the leaf's own box).
  void leavesInBox(const Box& box, const std::function<void(const Leaf&)>& f) const;
  // First leaf with value > threshold along the ray origin + t*dir, t in
  // [0, max_range_m] (dir need not be unit; distance is in units of |dir|=1).
  [[nodiscard]] std::optional<RayHit> raycast(const Vec3& origin, const Vec3& dir, double max_range_m,
                                              int32_t threshold = 0) const;
  // Distance from p to the nearest leaf with value > threshold within radius;
  // nullopt when none is that close.
  [[nodiscard]] std::optional<double> clearance(const Vec3& p, double radius_m, int32_t threshold = 0) const;
  // Leaves changed after version v (what the merger and the ground link consume).
  void changedSince(uint32_t v, const std::function<void(const Leaf&)>& f) const;
  void forEachLeaf(const std::function<void(const Leaf&)>& f) const;
  // A coarse view: the nodes whose largest extent is < cell_size_m (or leaves
  // above that size), with their parent value (mean or max).
  void forEachCoarse(double cell_size_m, const std::function<void(const Leaf&)>& f) const;

  // How many nodes adding `box` would create in a tree of these options
  // where the box's region is one leaf (a dry run of addBox's cutting, on
  // the lattice the tree grows along), stopping at `limit` + 1. A leaf of a
  // tree with the same options costs a few nodes per level; a box whose faces
  // are off the lattice is cut down to the minimum cell along them (an 800 m
  // box at 0.5 m: ~6 million), which is why the merger asks first.
  // on_lattice (may be null): the box is one node of the lattice (to within
  // addBox's rounding), as every leaf of such a tree is.
  [[nodiscard]] static size_t addCost(const Box& box, const KdTreeOptions& options, size_t limit,
                                      bool* on_lattice = nullptr);

  [[nodiscard]] uint32_t version() const { return version_; }
  [[nodiscard]] const Box& rootBox() const { return root_box_; }
  // Grows the root (when the options allow) until it contains b; the new
  // parts hold init_value. False when it cannot (grow off, or beyond the
  // world limit): then b's outside part is dropped by addBox too.
  bool reserve(const Box& b) { return growToContain(b); }
  [[nodiscard]] const KdTreeOptions& options() const { return opt_; }
  [[nodiscard]] size_t nodeCount() const { return pool_.size() - free_pairs_.size() * 2; }
  [[nodiscard]] size_t leafCount() const { return (nodeCount() + 1) / 2; }
  [[nodiscard]] size_t memoryBytes() const;
  [[nodiscard]] uint64_t rejectedBoxes() const { return rejected_; }
  [[nodiscard]] uint64_t outsideBoxes() const { return outside_; }
  [[nodiscard]] uint32_t growSteps() const { return grow_steps_; }
  [[nodiscard]] int depth() const;

  // Serialisation (see core/map_codec.hpp for files): nodes in pre-order.
  struct Snapshot {
    KdTreeOptions options;
    Box root_box;
    uint32_t grow_steps = 0;
    uint32_t version = 0;
    std::vector<std::pair<uint8_t, int32_t>> preorder;  // (axis, value)
  };
  [[nodiscard]] Snapshot snapshot() const;
  // Rebuilds from a snapshot; throws std::invalid_argument when malformed.
  static KdTree fromSnapshot(const Snapshot& s);

  // Value at every point equal (leaf structure may differ)? Compared on the
  // leaves of both trees; exact.
  [[nodiscard]] bool sameFunction(const KdTree& other) const;

 private:
  uint32_t allocPair();
  void freeSubtree(uint32_t n);
  uint8_t chooseSplit(const Box& b) const;
  static uint8_t chooseSplit(const Box& b, const KdTreeOptions& o);
  bool split(uint32_t n, const Box& b);
  void markAll(uint32_t n, int32_t value, AddMode mode);
  // A box (or a part of it, cut at the split planes above) on its way down.
  struct Pending {
    Vec3 lo, hi;
    int32_t value;
  };
  // Where pending_[begin, end) reach: the least lo, the least hi and the greatest hi per axis.
  struct Extent {
    Vec3 lo_min, hi_min, hi_max;
  };
  [[nodiscard]] Extent extentOf(size_t begin, size_t end) const;
  // Applies pending_[begin, end) (extent ext) to node n (box nb), in order, then drops them.
  void add(uint32_t n, Box nb, size_t begin, size_t end, AddMode mode, const Extent& ext);
  // Checks a box of addBoxes and queues it in pending_ (true); a box the root must grow for first
  // sends the queued ones down the root as it is (the order of the calls one by one).
  bool admit(const Box& box, int32_t value, AddMode mode, bool& versioned, size_t& taken);
  void flushPending(AddMode mode, size_t& taken);
  void refreshParent(uint32_t n);
  size_t congl(uint32_t n, uint32_t since);
  bool growToContain(const Box& b);
  static Box childBox(const Box& b, uint8_t axis, int which);

  KdTreeOptions opt_;
  NodePool pool_;
  std::vector<uint32_t> free_pairs_;
  std::vector<Pending> pending_;  // addBoxes' work list (kept for its capacity)
  std::vector<uint8_t> cover_;    // per pending entry: covers the node being visited
  std::vector<uint32_t> path_;    // nodes passed on the way down, to refresh on the way up
  Box root_box_;
  uint32_t root_ = 0;
  uint32_t version_ = 1;
  uint32_t congl_version_ = 0;
  uint32_t grow_steps_ = 0;
  uint64_t rejected_ = 0;
  uint64_t outside_ = 0;
};

}  // namespace helimap::core

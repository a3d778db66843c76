#include "helimap/core/kd_tree.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace helimap::core {
namespace {
constexpr double kCubeRootOneHalf = 0.793700526;  // appendix C.1
constexpr double kWorldLimit = 1.0e7;             // m; beyond this boxes are rejected
constexpr uint32_t kMaxGrowSteps = 160;
// Fixed growth cycle (axis, +1 / -1): see the header.
constexpr int kGrowAxis[6] = {0, 1, 0, 1, 2, 2};
constexpr int kGrowDir[6] = {-1, -1, +1, +1, -1, +1};

// Appendix C.14 case 3: the incoming box [lo, hi) covers node box nb to within
// rounddown on every side (kThesisX1: the thesis' test, x1 three times).
// b lies within outer (faces included): the root holds it without growing.
bool within(const Box& b, const Box& outer) {
  return (b.lo.array() >= outer.lo.array()).all() && (b.hi.array() <= outer.hi.array()).all();
}

bool covers(const Vec3& lo, const Vec3& hi, const Box& nb, double rounddown, CoverTest test) {
  if (!(lo.array() < nb.lo.array() + rounddown).all()) return false;
  if (test == CoverTest::kThesisX1) return hi.x() >= nb.hi.x() - rounddown;
  return (hi.array() >= nb.hi.array() - rounddown).all();
}
}  // namespace

void KdTreeOptions::validate() const {
  if (!initial_box.valid()) throw std::invalid_argument("kd-tree: initial_box must be finite with lo < hi");
  if ((initial_box.lo.array().abs() > kWorldLimit).any() || (initial_box.hi.array().abs() > kWorldLimit).any())
    throw std::invalid_argument("kd-tree: initial_box must lie within +-1e7 m");
  if (!(min_cell_size_m >= 1e-6 && min_cell_size_m <= 1e6))
    throw std::invalid_argument("kd-tree: min_cell_size_m must be in [1e-6, 1e6] m");
  if ((initial_box.size().array() < min_cell_size_m).any())
    throw std::invalid_argument("kd-tree: initial_box must be at least min_cell_size_m on every axis");
  if (merge_tolerance < 0) throw std::invalid_argument("kd-tree: merge_tolerance must be >= 0");
  if (!(flat_z_weight >= 1.0 && flat_z_weight <= 1e6))
    throw std::invalid_argument("kd-tree: flat_z_weight must be in [1, 1e6]");
}

KdTree::KdTree(const KdTreeOptions& options) : opt_(options) {
  opt_.validate();
  root_box_ = opt_.initial_box;
  pool_.push_back(Node{opt_.init_value, 0, version_, kLeaf, {0, 0, 0}});
}

size_t KdTree::memoryBytes() const {
  return pool_.memoryBytes() + free_pairs_.capacity() * sizeof(uint32_t) + sizeof(*this);
}

Box KdTree::childBox(const Box& b, uint8_t axis, int which) {
  Box c = b;
  const double sp = 0.5 * (b.lo[axis] + b.hi[axis]);
  if (which == 0)
    c.hi[axis] = sp;
  else
    c.lo[axis] = sp;
  return c;
}

uint32_t KdTree::allocPair() {
  if (!free_pairs_.empty()) {
    const uint32_t p = free_pairs_.back();
    free_pairs_.pop_back();
    return p;
  }
  if (pool_.size() + 2 >= (size_t(1) << 31)) throw std::length_error("kd-tree: node pool full");
  const auto p = static_cast<uint32_t>(pool_.size());
  pool_.growBy(2);
  return p;
}

void KdTree::freeSubtree(uint32_t n) {
  Node& nd = pool_[n];
  if (nd.axis == kLeaf) return;
  const uint32_t c = nd.child;
  nd.axis = kLeaf;
  freeSubtree(c);
  freeSubtree(c + 1);
  free_pairs_.push_back(c);
}

uint8_t KdTree::chooseSplit(const Box& b) const {
  return chooseSplit(b, opt_);
}

uint8_t KdTree::chooseSplit(const Box& b, const KdTreeOptions& opt_) {
  const Vec3 s = b.size();
  const double dbl = 2.0 * opt_.min_cell_size_m;
  if (opt_.split_policy == SplitPolicy::kLongestAxis) {
    // appendix C.13 get_next_gmap_split, including its tie-breaking
    uint8_t a;
    if (s.x() > s.y())
      a = s.x() > s.z() ? 0 : 2;
    else
      a = s.y() > s.z() ? 1 : 2;
    return s[a] >= dbl ? a : kLeaf;
  }
  // FlatZ: z competes with a weight, so cells become thin in z first.
  std::array<std::pair<double, uint8_t>, 3> c{{{s.x(), 0}, {s.y(), 1}, {s.z() * opt_.flat_z_weight, 2}}};
  std::sort(c.begin(), c.end(), [](auto& l, auto& r) { return l.first > r.first; });
  for (const auto& [w, a] : c)
    if (s[a] >= dbl) return a;
  return kLeaf;
}

bool KdTree::split(uint32_t n, const Box& b) {
  const uint8_t a = chooseSplit(b);
  if (a == kLeaf) return false;
  const uint32_t c = allocPair();  // may reallocate pool_: index only
  // Departure: children inherit the parent's value (thesis: init_occupied),
  // and its version: a split alone changes no value, so a consumer applying
  // changed leaves (which splits its own tree the same way) needs only the
  // children that really change. kInitValue (the thesis): children that do
  // not hold the leaf's value carry the new version.
  const int32_t v = opt_.split_children == SplitChildren::kInherit ? pool_[n].value : opt_.init_value;
  const uint32_t old = v == pool_[n].value ? pool_[n].version : version_;
  pool_[c] = Node{v, 0, old, kLeaf, {0, 0, 0}};
  pool_[c + 1] = Node{v, 0, old, kLeaf, {0, 0, 0}};
  pool_[n].child = c;
  pool_[n].axis = a;
  pool_[n].version = version_;
  return true;
}

void KdTree::refreshParent(uint32_t n) {
  Node& nd = pool_[n];
  if (nd.axis == kLeaf) return;
  const Node& a = pool_[nd.child];
  const Node& b = pool_[nd.child + 1];
  if (opt_.parent_value == ParentValue::kMean)
    nd.value = static_cast<int32_t>((int64_t(a.value) + b.value) / 2);
  else
    nd.value = std::max(a.value, b.value);
  if (a.version == version_ || b.version == version_) nd.version = version_;
}

void KdTree::markAll(uint32_t n, int32_t value, AddMode mode) {
  if (pool_[n].axis == kLeaf) {
    Node& nd = pool_[n];
    int32_t nv;
    if (mode == AddMode::kAdd) {
      const int64_t s = int64_t(nd.value) + value;
      nv = static_cast<int32_t>(
          std::clamp<int64_t>(s, std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::max()));
    } else {
      nv = value;
    }
    if (nv != nd.value) {
      nd.value = nv;
      nd.version = version_;
    }
    return;
  }
  const uint32_t c = pool_[n].child;
  markAll(c, value, mode);
  markAll(c + 1, value, mode);
  refreshParent(n);
}

KdTree::Extent KdTree::extentOf(size_t begin, size_t end) const {
  Extent e{pending_[begin].lo, pending_[begin].hi, pending_[begin].hi};
  for (size_t k = begin + 1; k < end; ++k) {
    e.lo_min = e.lo_min.cwiseMin(pending_[k].lo);
    e.hi_min = e.hi_min.cwiseMin(pending_[k].hi);
    e.hi_max = e.hi_max.cwiseMax(pending_[k].hi);
  }
  return e;
}

void KdTree::add(uint32_t n, Box nb, size_t begin, size_t end, AddMode mode, const Extent& ext) {
  const double minc = opt_.min_cell_size_m;
  const double roundup = kCubeRootOneHalf * minc;
  const double rounddown = minc - roundup;
  // Down through the nodes where the boxes' extent alone decides: none of them can cover the node
  // (on some axis they all start past its low face, or, where the cover test looks at the high
  // face, all end short of it, beyond the tolerance) and all of them lie on one side of its split
  // plane, uncut (the many levels above a local window's boxes). A leaf on the way is split, as the
  // first of them would split it.
  const bool all_hi = opt_.cover_test == CoverTest::kAllAxes;
  const size_t path0 = path_.size();
  while (true) {
    const bool none_covers = (ext.lo_min.array() >= nb.lo.array() + rounddown).any() ||
                             ext.hi_max.x() < nb.hi.x() - rounddown ||
                             (all_hi && (ext.hi_max.array() < nb.hi.array() - rounddown).any());
    if (!none_covers) break;
    if (pool_[n].axis == kLeaf && !split(n, nb)) break;
    const uint8_t a = pool_[n].axis;
    const double sp = 0.5 * (nb.lo[a] + nb.hi[a]);
    int w;
    if (ext.hi_max[a] < sp + rounddown)
      w = 0;  // every box below (as the per-box test: lo < hi < sp + rounddown)
    else if (ext.lo_min[a] >= sp - rounddown && ext.hi_min[a] >= sp + rounddown)
      w = 1;  // every box above, and none of them below
    else
      break;
    path_.push_back(n);
    n = pool_[n].child + static_cast<uint32_t>(w);
    nb = childBox(nb, a, w);
  }
  // 3) which of the boxes cover the node to within rounddown on every side (indices >= end are the
  // deeper calls', so these flags stay while this node is visited)
  if (cover_.size() < end) cover_.resize(std::max(end, 2 * cover_.size()));
  for (size_t i = begin; i < end; ++i)
    cover_[i] = covers(pending_[i].lo, pending_[i].hi, nb, rounddown, opt_.cover_test) ? 1 : 0;
  size_t i = begin;
  while (i < end) {
    if (cover_[i]) {
      markAll(n, pending_[i].value, mode);
      ++i;
      continue;
    }
    // a run of boxes that do not cover it: 4) split (if not yet) and take the run down, each box
    // cut at the split plane, in order
    size_t j = i + 1;
    while (j < end && !cover_[j]) ++j;
    if (pool_[n].axis == kLeaf && !split(n, nb)) {
      for (; i < j; ++i) markAll(n, pending_[i].value, mode);  // too small to split: mark anyway (C.14)
      continue;
    }
    const uint8_t a = pool_[n].axis;
    const uint32_t c = pool_[n].child;
    const double sp = 0.5 * (nb.lo[a] + nb.hi[a]);
    const auto below = [&](const Pending& p) { return p.lo[a] < sp + rounddown && p.hi[a] < sp + rounddown; };
    const auto above = [&](const Pending& p) { return p.lo[a] >= sp - rounddown && p.hi[a] >= sp - rounddown; };
    // the whole run on one side, uncut: taken down in place (its cover flags at this node are no
    // longer needed)
    bool all0 = true, all1 = true;
    for (size_t k = i; k < j && (all0 || all1); ++k) {
      const bool b = below(pending_[k]);
      all0 = all0 && b;
      all1 = all1 && !b && above(pending_[k]);
    }
    if (all0 || all1) {
      add(all0 ? c : c + 1, childBox(nb, a, all0 ? 0 : 1), i, j, mode, i == begin && j == end ? ext : extentOf(i, j));
      refreshParent(n);
      i = j;
      continue;
    }
    const size_t base = pending_.size();
    for (size_t k = i; k < j; ++k) {  // child 0's parts
      Pending p = pending_[k];        // a copy: push_back may move the list
      if (below(p)) {
        pending_.push_back(p);
      } else if (!above(p)) {
        p.hi[a] = sp;
        pending_.push_back(p);
      }
    }
    const size_t mid = pending_.size();
    for (size_t k = i; k < j; ++k) {  // child 1's parts
      Pending p = pending_[k];
      if (below(p)) continue;
      if (!above(p)) p.lo[a] = sp;
      pending_.push_back(p);
    }
    const size_t top = pending_.size();
    if (mid > base) add(c, childBox(nb, a, 0), base, mid, mode, extentOf(base, mid));
    if (top > mid) add(c + 1, childBox(nb, a, 1), mid, top, mode, extentOf(mid, top));
    pending_.resize(base);
    refreshParent(n);
    i = j;
  }
  // the parents of the nodes passed on the way down, deepest first
  while (path_.size() > path0) {
    refreshParent(path_.back());
    path_.pop_back();
  }
}

size_t KdTree::addCost(const Box& box, const KdTreeOptions& o, size_t limit, bool* on_lattice) {
  if (on_lattice) *on_lattice = false;
  if (!box.valid()) return 0;
  // the roots the tree grows through (the fixed sequence of growToContain): roots[j] is made of
  // roots[j - 1] and a fresh half along grow axis (j - 1) % 6
  std::vector<Box> roots{o.initial_box};
  while (!within(box, roots.back())) {
    const auto g = static_cast<uint32_t>(roots.size() - 1);
    if (!o.grow || g >= kMaxGrowSteps) {
      if (o.outside == OutsideBoxes::kMarkBorder) break;  // applied to the root as it is
      return 0;                                           // addBox refuses it: no cost
    }
    Box r = roots.back();
    const int k = static_cast<int>(g % 6);
    const double len = r.hi[kGrowAxis[k]] - r.lo[kGrowAxis[k]];
    if (kGrowDir[k] > 0)
      r.hi[kGrowAxis[k]] += len;
    else
      r.lo[kGrowAxis[k]] -= len;
    if ((r.lo.array().abs() > 2 * kWorldLimit).any() || (r.hi.array().abs() > 2 * kWorldLimit).any()) {
      if (o.outside == OutsideBoxes::kMarkBorder) break;
      return 0;
    }
    roots.push_back(r);
  }
  const double minc = o.min_cell_size_m;
  const double rounddown = minc - kCubeRootOneHalf * minc;
  size_t nodes = 0;
  // the recursion of add(), creating nothing; an explicit stack (the cuts can be deep). level j > 0:
  // the node is roots[j], split at roots[j - 1]'s face; 0: split by the policy
  struct Item {
    Box nb;
    Vec3 lo, hi;
    size_t level;
  };
  std::vector<Item> stack{{roots.back(), box.lo, box.hi, roots.size() - 1}};
  bool cut = false;  // the box was cut in two somewhere: not one node of the lattice
  while (!stack.empty() && nodes <= limit) {
    const Item it = stack.back();
    stack.pop_back();
    if (covers(it.lo, it.hi, it.nb, rounddown, o.cover_test)) continue;
    uint8_t a = it.level > 0 ? static_cast<uint8_t>(kGrowAxis[(it.level - 1) % 6]) : chooseSplit(it.nb, o);
    size_t level = it.level;
    if (level > 0) {
      // a grown root that conglomerated into one leaf is split again by the policy, whose axis may
      // not be the growth axis: a tree may hold either, so a box cut by one but not the other
      // follows the other (the policy's lattice from there down)
      const uint8_t p = chooseSplit(it.nb, o);
      auto straddles = [&](uint8_t ax) {
        const double m = 0.5 * (it.nb.lo[ax] + it.nb.hi[ax]);
        return !(it.lo[ax] < m + rounddown && it.hi[ax] < m + rounddown) &&
               !(it.lo[ax] >= m - rounddown && it.hi[ax] >= m - rounddown);
      };
      if (p != kLeaf && p != a && straddles(a) && !straddles(p)) {
        a = p;
        level = 0;
      }
    }
    if (a == kLeaf) {
      cut = true;  // smaller than the minimum cell: marks a whole cell it only partly covers
      continue;
    }
    nodes += 2;
    // children 0 (low) and 1 (high), and which of them is the older root when growing
    const size_t lvl0 = level > 0 && kGrowDir[(level - 1) % 6] > 0 ? level - 1 : 0;
    const size_t lvl1 = level > 0 && kGrowDir[(level - 1) % 6] < 0 ? level - 1 : 0;
    const double sp = 0.5 * (it.nb.lo[a] + it.nb.hi[a]);
    if (it.lo[a] < sp + rounddown && it.hi[a] < sp + rounddown) {
      stack.push_back({childBox(it.nb, a, 0), it.lo, it.hi, lvl0});
    } else if (it.lo[a] >= sp - rounddown && it.hi[a] >= sp - rounddown) {
      stack.push_back({childBox(it.nb, a, 1), it.lo, it.hi, lvl1});
    } else {
      Vec3 h0 = it.hi, l1 = it.lo;
      h0[a] = sp;
      l1[a] = sp;
      cut = true;
      stack.push_back({childBox(it.nb, a, 0), it.lo, h0, lvl0});
      stack.push_back({childBox(it.nb, a, 1), l1, it.hi, lvl1});
    }
  }
  if (on_lattice) *on_lattice = !cut && nodes <= limit;
  return nodes;
}

bool KdTree::growToContain(const Box& b) {
  while (!within(b, root_box_)) {
    if (!opt_.grow || grow_steps_ >= kMaxGrowSteps) return false;
    const int k = static_cast<int>(grow_steps_ % 6);
    const auto a = static_cast<uint8_t>(kGrowAxis[k]);
    const int dir = kGrowDir[k];
    const double len = root_box_.hi[a] - root_box_.lo[a];
    Box nb = root_box_;
    if (dir > 0)
      nb.hi[a] += len;
    else
      nb.lo[a] -= len;
    if ((nb.lo.array().abs() > 2 * kWorldLimit).any() || (nb.hi.array().abs() > 2 * kWorldLimit).any()) return false;
    const uint32_t c = allocPair();
    const Node old = pool_[root_];
    const Node fresh{opt_.init_value, 0, version_, kLeaf, {0, 0, 0}};
    pool_[c] = dir > 0 ? old : fresh;
    pool_[c + 1] = dir > 0 ? fresh : old;
    pool_[root_] = Node{old.value, c, version_, a, {0, 0, 0}};
    refreshParent(root_);
    root_box_ = nb;
    ++grow_steps_;
  }
  return true;
}

bool KdTree::addBox(const Box& box, int32_t value) {
  return addBox(box, value, opt_.add_mode);
}

bool KdTree::addBox(const Box& box, int32_t value, AddMode mode) {
  const ValuedBox b{box, value};
  return addBoxes({&b, 1}, mode) == 1;
}

size_t KdTree::addBoxes(std::span<const ValuedBox> boxes) {
  return addBoxes(boxes, opt_.add_mode);
}

bool KdTree::admit(const Box& box, int32_t value, AddMode mode, bool& versioned, size_t& taken) {
  if (!box.valid() || (box.lo.array().abs() > kWorldLimit).any() || (box.hi.array().abs() > kWorldLimit).any()) {
    ++rejected_;
    return false;
  }
  if (!versioned) ++version_;  // one version for the whole span
  versioned = true;
  if (!within(box, root_box_)) {
    // the boxes before it go down the root as it is now, as the calls one by one would take them
    flushPending(mode, taken);
    if (!growToContain(box)) {
      if (opt_.outside != OutsideBoxes::kMarkBorder) {
        ++rejected_;
        return false;
      }
      ++outside_;  // the thesis' recursion marks the border cells nearest to its outside parts
    }
  }
  pending_.push_back({box.lo, box.hi, value});
  return true;
}

void KdTree::flushPending(AddMode mode, size_t& taken) {
  const size_t n = pending_.size();
  if (n > 0) add(root_, root_box_, 0, n, mode, extentOf(0, n));
  pending_.clear();
  taken += n;
}

size_t KdTree::addBoxes(std::span<const ValuedBox> boxes, AddMode mode) {
  pending_.clear();
  bool versioned = false;
  size_t taken = 0;
  for (const auto& b : boxes) admit(b.box, b.value, mode, versioned, taken);
  flushPending(mode, taken);
  return taken;
}

size_t KdTree::congl(uint32_t n, uint32_t since) {
  if (pool_[n].axis == kLeaf || pool_[n].version <= since) return 0;
  const uint32_t c = pool_[n].child;
  size_t merges = congl(c, since) + congl(c + 1, since);
  const Node& a = pool_[c];
  const Node& b = pool_[c + 1];
  const auto sign = [](int32_t v) { return (v > 0) - (v < 0); };
  if (a.axis == kLeaf && b.axis == kLeaf && std::llabs(int64_t(a.value) - b.value) <= opt_.merge_tolerance &&
      (opt_.merge_across_sign || sign(a.value) == sign(b.value))) {
    // C.15: parent = (child0 + child1) / 2, C integer division.
    const auto v = static_cast<int32_t>((int64_t(a.value) + b.value) / 2);
    freeSubtree(n);
    pool_[n].value = v;
    pool_[n].version = version_;
    ++merges;
  } else {
    refreshParent(n);
  }
  return merges;
}

size_t KdTree::conglomerate() {
  ++version_;
  const size_t m = congl(root_, congl_version_);
  if (m == 0) --version_;  // nothing changed: no node carries the new version
  congl_version_ = version_;
  if (free_pairs_.size() * 2 > pool_.size() / 8 && pool_.size() > 1024) compact();
  return m;
}

void KdTree::compact() {
  NodePool out;
  out.push_back(pool_[root_]);
  // breadth-first copy: each node's children are copied as a pair and its
  // child index rewritten to the new position
  for (size_t i = 0; i < out.size(); ++i) {
    if (out[i].axis == kLeaf) continue;
    const uint32_t c = out[i].child;
    out[i].child = static_cast<uint32_t>(out.size());
    out.push_back(pool_[c]);
    out.push_back(pool_[c + 1]);
  }
  pool_.swap(out);
  root_ = 0;
  free_pairs_.clear();
  free_pairs_.shrink_to_fit();
}

size_t KdTree::conglomerateFull() {
  ++version_;
  const size_t m = congl(root_, 0);
  congl_version_ = version_;
  return m;
}

// ---- queries ---------------------------------------------------------------

std::optional<Leaf> KdTree::leafAt(const Vec3& p) const {
  if (!p.allFinite()) return std::nullopt;
  if (!((p.array() >= root_box_.lo.array()).all() && (p.array() <= root_box_.hi.array()).all())) return std::nullopt;
  uint32_t n = root_;
  Box b = root_box_;
  while (pool_[n].axis != kLeaf) {
    const uint8_t a = pool_[n].axis;
    const double sp = 0.5 * (b.lo[a] + b.hi[a]);
    const int w = p[a] < sp ? 0 : 1;
    b = childBox(b, a, w);
    n = pool_[n].child + w;
  }
  return Leaf{b, pool_[n].value};
}

void KdTree::leavesInBox(const Box& q, const std::function<void(const Leaf&)>& f) const {
  struct It {
    uint32_t n;
    Box b;
  };
  std::vector<It> st{{root_, root_box_}};
  while (!st.empty()) {
    It it = st.back();
    st.pop_back();
    if (!it.b.intersects(q)) continue;
    const Node& nd = pool_[it.n];
    if (nd.axis == kLeaf) {
      f({it.b, nd.value});
      continue;
    }
    st.push_back({nd.child + 1, childBox(it.b, nd.axis, 1)});
    st.push_back({nd.child, childBox(it.b, nd.axis, 0)});
  }
}

std::optional<BoxStats> KdTree::statsInBox(const Box& q) const {
  if (!q.valid()) return std::nullopt;
  BoxStats s;
  s.min = std::numeric_limits<int32_t>::max();
  s.max = std::numeric_limits<int32_t>::min();
  double wsum = 0;
  leavesInBox(q, [&](const Leaf& l) {
    const Box i{l.box.lo.cwiseMax(q.lo), l.box.hi.cwiseMin(q.hi)};
    const double v = i.volume();
    s.min = std::min(s.min, l.value);
    s.max = std::max(s.max, l.value);
    wsum += v * l.value;
    s.covered_volume += v;
    ++s.leaves;
  });
  if (s.leaves == 0) return std::nullopt;
  s.mean = s.covered_volume > 0 ? wsum / s.covered_volume : 0;
  return s;
}

namespace {
bool rayBox(const Vec3& o, const Vec3& d, const Box& b, double& t0, double& t1) {
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) {
      if (o[i] < b.lo[i] || o[i] > b.hi[i]) return false;
      continue;
    }
    double ta = (b.lo[i] - o[i]) / d[i], tb = (b.hi[i] - o[i]) / d[i];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}
}  // namespace

std::optional<RayHit> KdTree::raycast(const Vec3& origin, const Vec3& dir_in, double max_range,
                                      int32_t threshold) const {
  if (!origin.allFinite() || !dir_in.allFinite() || dir_in.norm() == 0 || !(max_range >= 0)) return std::nullopt;
  const Vec3 d = dir_in.normalized();
  std::function<std::optional<RayHit>(uint32_t, const Box&)> visit = [&](uint32_t n,
                                                                         const Box& b) -> std::optional<RayHit> {
    double t0 = 0, t1 = max_range;
    if (!rayBox(origin, d, b, t0, t1)) return std::nullopt;
    const Node& nd = pool_[n];
    if (nd.axis == kLeaf) {
      if (nd.value > threshold) return RayHit{t0, {b, nd.value}};
      return std::nullopt;
    }
    const Box b0 = childBox(b, nd.axis, 0), b1 = childBox(b, nd.axis, 1);
    double a0 = 0, a1 = max_range, c0 = 0, c1 = max_range;
    const bool h0 = rayBox(origin, d, b0, a0, a1);
    const bool h1 = rayBox(origin, d, b1, c0, c1);
    const uint32_t ch = nd.child;
    if (h0 && (!h1 || a0 <= c0)) {
      if (auto r = visit(ch, b0)) return r;
      return h1 ? visit(ch + 1, b1) : std::nullopt;
    }
    if (h1) {
      if (auto r = visit(ch + 1, b1)) return r;
      return h0 ? visit(ch, b0) : std::nullopt;
    }
    return std::nullopt;
  };
  return visit(root_, root_box_);
}

std::optional<double> KdTree::clearance(const Vec3& p, double radius, int32_t threshold) const {
  if (!p.allFinite() || !(radius >= 0)) return std::nullopt;
  double best2 = radius * radius;
  bool found = false;
  struct It {
    uint32_t n;
    Box b;
  };
  std::vector<It> st{{root_, root_box_}};
  while (!st.empty()) {
    It it = st.back();
    st.pop_back();
    const double d2 = it.b.squaredDistance(p);
    if (d2 > best2) continue;
    const Node& nd = pool_[it.n];
    if (nd.axis == kLeaf) {
      if (nd.value > threshold) {
        best2 = d2;
        found = true;
      }
      continue;
    }
    // Parents hold max only with ParentValue::kMax; with kMean we cannot prune
    // on value, only on distance.
    if (opt_.parent_value == ParentValue::kMax && nd.value <= threshold) continue;
    const Box b0 = childBox(it.b, nd.axis, 0), b1 = childBox(it.b, nd.axis, 1);
    // push the farther first so the nearer is explored first
    if (b0.squaredDistance(p) <= b1.squaredDistance(p)) {
      st.push_back({nd.child + 1, b1});
      st.push_back({nd.child, b0});
    } else {
      st.push_back({nd.child, b0});
      st.push_back({nd.child + 1, b1});
    }
  }
  if (!found) return std::nullopt;
  return std::sqrt(best2);
}

void KdTree::changedSince(uint32_t v, const std::function<void(const Leaf&)>& f) const {
  struct It {
    uint32_t n;
    Box b;
  };
  std::vector<It> st{{root_, root_box_}};
  while (!st.empty()) {
    It it = st.back();
    st.pop_back();
    const Node& nd = pool_[it.n];
    if (nd.version <= v) continue;
    if (nd.axis == kLeaf) {
      f({it.b, nd.value});
      continue;
    }
    st.push_back({nd.child + 1, childBox(it.b, nd.axis, 1)});
    st.push_back({nd.child, childBox(it.b, nd.axis, 0)});
  }
}

void KdTree::forEachLeaf(const std::function<void(const Leaf&)>& f) const {
  changedSince(0, f);
}

void KdTree::forEachCoarse(double cs, const std::function<void(const Leaf&)>& f) const {
  struct It {
    uint32_t n;
    Box b;
  };
  std::vector<It> st{{root_, root_box_}};
  while (!st.empty()) {
    It it = st.back();
    st.pop_back();
    const Node& nd = pool_[it.n];
    if (nd.axis == kLeaf || it.b.size().maxCoeff() < cs) {
      f({it.b, nd.value});
      continue;
    }
    st.push_back({nd.child + 1, childBox(it.b, nd.axis, 1)});
    st.push_back({nd.child, childBox(it.b, nd.axis, 0)});
  }
}

int KdTree::depth() const {
  int best = 0;
  std::vector<std::pair<uint32_t, int>> st{{root_, 0}};
  while (!st.empty()) {
    auto [n, d] = st.back();
    st.pop_back();
    best = std::max(best, d);
    if (pool_[n].axis != kLeaf) {
      st.push_back({pool_[n].child, d + 1});
      st.push_back({pool_[n].child + 1, d + 1});
    }
  }
  return best;
}

KdTree::Snapshot KdTree::snapshot() const {
  Snapshot s;
  s.options = opt_;
  s.root_box = root_box_;
  s.grow_steps = grow_steps_;
  s.version = version_;
  s.preorder.reserve(nodeCount());
  std::vector<uint32_t> st{root_};
  while (!st.empty()) {
    const uint32_t n = st.back();
    st.pop_back();
    s.preorder.emplace_back(pool_[n].axis, pool_[n].value);
    if (pool_[n].axis != kLeaf) {
      st.push_back(pool_[n].child + 1);
      st.push_back(pool_[n].child);
    }
  }
  return s;
}

KdTree KdTree::fromSnapshot(const Snapshot& s) {
  KdTreeOptions o = s.options;
  KdTree t(o);  // validates options
  if (!s.root_box.valid()) throw std::invalid_argument("kd-tree snapshot: invalid root box");
  // the root only ever grows from the initial box, and never past twice the world limit
  if ((s.root_box.lo.array().abs() > 2 * kWorldLimit).any() || (s.root_box.hi.array().abs() > 2 * kWorldLimit).any())
    throw std::invalid_argument("kd-tree snapshot: root box beyond +-2e7 m");
  if ((s.root_box.lo.array() > o.initial_box.lo.array()).any() ||
      (s.root_box.hi.array() < o.initial_box.hi.array()).any())
    throw std::invalid_argument("kd-tree snapshot: root box does not contain the initial box");
  if (s.preorder.empty()) throw std::invalid_argument("kd-tree snapshot: no nodes");
  if (s.grow_steps > kMaxGrowSteps) throw std::invalid_argument("kd-tree snapshot: too many grow steps");
  t.root_box_ = s.root_box;
  t.grow_steps_ = s.grow_steps;
  t.version_ = std::max<uint32_t>(s.version, 1);
  t.pool_.clear();
  t.pool_.push_back(Node{0, 0, t.version_, kLeaf, {0, 0, 0}});
  // Rebuild: a stack of node indices waiting for their content.
  std::vector<uint32_t> pending{0};
  size_t i = 0;
  while (!pending.empty()) {
    if (i >= s.preorder.size()) throw std::invalid_argument("kd-tree snapshot: truncated node list");
    const uint32_t n = pending.back();
    pending.pop_back();
    const auto [axis, value] = s.preorder[i++];
    if (axis > kLeaf) throw std::invalid_argument("kd-tree snapshot: bad axis at node " + std::to_string(i - 1));
    t.pool_[n].value = value;
    t.pool_[n].axis = axis;
    t.pool_[n].version = t.version_;
    if (axis != kLeaf) {
      if (pending.size() > 4096) throw std::invalid_argument("kd-tree snapshot: tree too deep");
      const auto c = static_cast<uint32_t>(t.pool_.size());
      t.pool_.push_back(Node{0, 0, t.version_, kLeaf, {0, 0, 0}});
      t.pool_.push_back(Node{0, 0, t.version_, kLeaf, {0, 0, 0}});
      t.pool_[n].child = c;
      pending.push_back(c + 1);
      pending.push_back(c);
    }
  }
  if (i != s.preorder.size()) throw std::invalid_argument("kd-tree snapshot: trailing nodes");
  // Boxes must stay >= min cell size: check depth against the root extent.
  bool too_small = false;
  t.forEachLeaf([&](const Leaf& l) {
    if ((l.box.size().array() < o.min_cell_size_m * 0.999).any()) too_small = true;
  });
  if (too_small) throw std::invalid_argument("kd-tree snapshot: a leaf is smaller than min_cell_size_m");
  t.congl_version_ = 0;
  return t;
}

bool KdTree::sameFunction(const KdTree& other) const {
  auto oneWay = [](const KdTree& a, const KdTree& b) {
    bool same = true;
    a.forEachLeaf([&](const Leaf& l) {
      if (!same) return;
      double covered = 0;
      b.leavesInBox(l.box, [&](const Leaf& m) {
        const Box i{l.box.lo.cwiseMax(m.box.lo), l.box.hi.cwiseMin(m.box.hi)};
        if (!i.valid()) return;
        covered += i.volume();
        if (m.value != l.value) same = false;
      });
      // parts of a's leaf outside b's root hold b's init value
      if (covered < l.box.volume() * (1 - 1e-9) && l.value != b.options().init_value) same = false;
    });
    return same;
  };
  return oneWay(*this, other) && oneWay(other, *this);
}

}  // namespace helimap::core

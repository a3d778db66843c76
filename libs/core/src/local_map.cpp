#include "helimap/core/local_map.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif
#include <limits>
#include <string>
#include <type_traits>

namespace helimap::core {
namespace {

// The thesis' ROUND macro (appendix C.1): round half up.
inline int thesisRound(double a) {
  return ((a - std::floor(a)) < 0.5) ? static_cast<int>(std::floor(a)) : static_cast<int>(std::ceil(a));
}

inline int positiveMod(long a, int n) {
  const long m = a % n;
  return static_cast<int>(m < 0 ? m + n : m);
}

// The thesis rule's addition, held to the cell's int16 range.
inline int16_t saturatingAdd(int32_t a, int32_t b) {
  const int64_t s = static_cast<int64_t>(a) + b;
  return static_cast<int16_t>(std::clamp<int64_t>(s, LocalMap::kCellMin, LocalMap::kCellMax));
}

}  // namespace

const char* toString(SampleResult r) {
  switch (r) {
    case SampleResult::kHit:
      return "hit";
    case SampleResult::kMiss:
      return "miss";
    case SampleResult::kRejectedNonFinite:
      return "non_finite";
    case SampleResult::kRejectedRangeLow:
      return "range_below_min";
    case SampleResult::kRejectedAngle:
      return "angle_outside_fov";
    case SampleResult::kOutsideGrid:
      return "outside_grid";
  }
  return "unknown";
}

void LocalMapOptions::validate() const {
  for (int i = 0; i < 3; ++i)
    if (dims[i] < 1 || dims[i] > 4096)
      throw std::invalid_argument("local map: dims[" + std::to_string(i) + "] must be in [1, 4096], got " +
                                  std::to_string(dims[i]));
  const double cells = double(dims[0]) * dims[1] * dims[2];
  if (cells > 512.0 * 1024 * 1024) throw std::invalid_argument("local map: more than 2^29 cells");
  if (!(cell_size_m > 0) || !std::isfinite(cell_size_m))
    throw std::invalid_argument("local map: cell_size_m must be > 0");
  if (!desired_offset_m.allFinite()) throw std::invalid_argument("local map: desired_offset_m must be finite");
  if (!(max_deviation_m >= 0)) throw std::invalid_argument("local map: max_deviation_m must be >= 0");
  if (rule == UpdateRule::kClamped && !(clamped.min < 0 && clamped.max > 0 && clamped.hit > 0 && clamped.miss < 0))
    throw std::invalid_argument("local map: clamped needs min < 0 < max, hit > 0 > miss");
  // cells are int16 (LocalMap::kCellMin..kCellMax)
  const auto cell_range = [](int32_t v) { return v >= LocalMap::kCellMin && v <= LocalMap::kCellMax; };
  if (rule == UpdateRule::kClamped &&
      !(cell_range(clamped.min) && cell_range(clamped.max) && cell_range(clamped.hit) && cell_range(clamped.miss)))
    throw std::invalid_argument(
        "local map: clamped min, max, hit and miss must be in [-32768, 32767] (cells are int16)");
  if (rule == UpdateRule::kThesis && !(cell_range(hit_points) && cell_range(miss_points)))
    throw std::invalid_argument("local map: hit_points and miss_points must be in [-32768, 32767] (cells are int16)");
  if (rule == UpdateRule::kClamped && clamped.mode == ClampedMode::kVisit &&
      !(clamped.near_weight >= 0 && clamped.near_weight <= 1 && clamped.behind_weight >= 0 &&
        clamped.behind_weight <= 4 && clamped.confirm_s >= 0 && std::isfinite(clamped.confirm_s)))
    throw std::invalid_argument(
        "local map: clamped.near_weight must be in [0, 1], behind_weight in [0, 4], confirm_s >= 0 and finite");
  if (thesis_compat && traversal != Traversal::kBresenham)
    throw std::invalid_argument("local map: thesis_compat needs traversal bresenham");
}

LocalMap::LocalMap(const LocalMapOptions& options) {
  reinitialize(options);
}

void LocalMap::reinitialize(const LocalMapOptions& options) {
  options.validate();
  opt_ = options;
  const size_t n = size_t(opt_.dims[0]) * opt_.dims[1] * opt_.dims[2];
  cell_.assign(n, Cell{0, 0, 0});
  prior_.assign(n, 0);
  // one entry per cell at most, plus the slot the branch-free walk writes before it knows
  const bool visit = opt_.rule == UpdateRule::kClamped && opt_.clamped.mode == ClampedMode::kVisit;
  touched_.assign(opt_.rule == UpdateRule::kClamped && !visit ? n + 1 : 0, 0);
  keep_ = visit ? kPending : 0;
  touched_n_ = 0;
  hit_ = opt_.clamped.hit;
  miss_ = opt_.clamped.miss;
  weighted_ = false;
  setMissWeights();
  pending_.clear();
  pending_seq_.clear();
  next_seq_ = 0;
  now_s_ = 0;
  changed_list_.assign(n + 1, 0);
  changed_n_ = 0;
  prior_used_ = false;
  in_batch_ = false;
  placed_ = false;
  origin_idx_ = {0, 0, 0};
  rebuildOffsets();
  anchor_ = Vec3::Zero();
  offset_ = offset_before_move_ = opt_.desired_offset_m;
}

size_t LocalMap::memoryBytes() const {
  size_t offsets = 0;
  for (const auto& o : soff_) offsets += o.size() * sizeof(int32_t);
  offsets += walk_idx_.capacity() * sizeof(uint32_t) + exact_q_.capacity() * sizeof(ExactRay);
  return cell_.size() * sizeof(Cell) + prior_.size() * sizeof(int32_t) + touched_.size() * sizeof(uint32_t) +
         changed_list_.size() * sizeof(uint32_t) + offsets + pending_.size() * sizeof(Pending) +
         pending_seq_.size() * (sizeof(uint32_t) + sizeof(uint64_t) + 16) + sizeof(*this);
}

void LocalMap::rebuildOffsets() {
  const auto& d = opt_.dims;
  const int32_t stride[3] = {d[1] * d[2], d[2], 1};
  for (int a = 0; a < 3; ++a) {
    soff_[a].resize(static_cast<size_t>(d[a]));
    for (int i = 0; i < d[a]; ++i) soff_[a][i] = positiveMod(long(origin_idx_[a]) + i, d[a]) * stride[a];
  }
}

Vec3 LocalMap::origin() const {
  return anchor_ + opt_.cell_size_m * Vec3(origin_idx_[0], origin_idx_[1], origin_idx_[2]);
}

size_t LocalMap::storageIndex(const Idx3& l) const {
  const auto& d = opt_.dims;
  if (unsigned(l[0]) < unsigned(d[0]) && unsigned(l[1]) < unsigned(d[1]) && unsigned(l[2]) < unsigned(d[2]))
    return size_t(soff_[0][l[0]]) + soff_[1][l[1]] + soff_[2][l[2]];
  const int sx = positiveMod(long(origin_idx_[0]) + l[0], d[0]);
  const int sy = positiveMod(long(origin_idx_[1]) + l[1], d[1]);
  const int sz = positiveMod(long(origin_idx_[2]) + l[2], d[2]);
  return (size_t(sx) * d[1] + sy) * d[2] + sz;
}

Box LocalMap::cellBox(const Idx3& l) const {
  const Vec3 lo = origin() + opt_.cell_size_m * Vec3(l[0], l[1], l[2]);
  return {lo, lo + Vec3::Constant(opt_.cell_size_m)};
}

Box LocalMap::toWorld(const CellBox& b) const {
  const Vec3 o = origin();
  const double c = opt_.cell_size_m;
  return {o + c * Vec3(b.lo[0], b.lo[1], b.lo[2]), o + c * Vec3(b.hi[0], b.hi[1], b.hi[2])};
}

size_t LocalMap::setPrior(const Box& world, int32_t value) {
  if (!placed_ || !world.lo.allFinite() || !world.hi.allFinite()) return 0;
  const Vec3 o = origin();
  Idx3 lo, hi;
  for (int i = 0; i < 3; ++i) {
    lo[i] = static_cast<int>(std::max(0.0, std::floor((world.lo[i] - o[i]) / opt_.cell_size_m + 1e-9)));
    hi[i] = static_cast<int>(std::min<double>(opt_.dims[i], std::ceil((world.hi[i] - o[i]) / opt_.cell_size_m - 1e-9)));
    if (lo[i] >= hi[i]) return 0;
  }
  size_t n = 0;
  prior_used_ = true;
  for (int x = lo[0]; x < hi[0]; ++x)
    for (int y = lo[1]; y < hi[1]; ++y)
      for (int z = lo[2]; z < hi[2]; ++z) {
        prior_[storageIndex({x, y, z})] = value;
        ++n;
      }
  return n;
}

std::optional<int32_t> LocalMap::valueAt(const Vec3& p) const {
  if (!placed_ || !p.allFinite()) return std::nullopt;
  const Vec3 u = (p - origin()) / opt_.cell_size_m;
  Idx3 l;
  for (int i = 0; i < 3; ++i) {
    const double f = std::floor(u[i]);
    if (f < 0 || f >= opt_.dims[i]) return std::nullopt;
    l[i] = static_cast<int>(f);
  }
  return at(l);
}

void LocalMap::place(const Vec3& s) {
  const double c = opt_.cell_size_m;
  if (opt_.lattice_aligned) {
    anchor_ = Vec3::Zero();
    const Vec3 o = (s - opt_.desired_offset_m) / c;
    for (int i = 0; i < 3; ++i) origin_idx_[i] = static_cast<int>(std::floor(o[i] + 0.5));
  } else {
    anchor_ = s - opt_.desired_offset_m;  // appendix C.3: map->x = heli_x - x_offset
    origin_idx_ = {0, 0, 0};
  }
  offset_ = offset_before_move_ = s - origin();
  placed_ = true;
  rebuildOffsets();
}

bool LocalMap::follow(const Vec3& s, const EvictFn& evict, const SeedFn& seed) {
  if (!s.allFinite()) return false;
  if (!placed_) {
    place(s);
    return false;
  }
  offset_before_move_ = offset_;
  const Vec3 delta = s - (origin() + opt_.desired_offset_m);
  if (delta.norm() < opt_.max_deviation_m) {
    offset_ = s - origin();
    return false;
  }
  Idx3 cd;
  for (int i = 0; i < 3; ++i) cd[i] = thesisRound(delta[i] / opt_.cell_size_m);
  const bool moved = cd[0] != 0 || cd[1] != 0 || cd[2] != 0;
  // a move inside a clamped batch: the batch so far is applied first (its
  // marks refer to cells that may leave the grid)
  const bool split_batch = moved && in_batch_;
  if (split_batch) endBatch();
  for (int i = 0; i < 3; ++i) shiftAxis(i, cd[i], evict, seed);
  if (moved) rebuildOffsets();
  if (moved && !pending_.empty()) {
    // unconfirmed end points whose cell left the grid are dropped (its flags were cleared with it)
    std::erase_if(pending_, [&](const Pending& p) {
      for (int i = 0; i < 3; ++i)
        if (unsigned(p.lattice[i] - origin_idx_[i]) >= unsigned(opt_.dims[i])) {
          if (livePending(p)) {
            pending_seq_.erase(p.storage);
            ++stats_.hits_unconfirmed;
          }
          return true;
        }
      return false;
    });
  }
  if (split_batch) beginBatch();
  offset_ = s - origin();
  if (moved) ++stats_.moves;
  return moved;
}

void LocalMap::shiftAxis(int axis, int delta, const EvictFn& evict, const SeedFn& seed) {
  if (delta == 0) return;
  const auto& d = opt_.dims;
  const int n = d[axis];
  const long o = origin_idx_[axis];
  const long o_new = o + delta;
  long e0, e1;  // entering lattice range [e0, e1)
  if (delta > 0) {
    e0 = std::max(o + n, o_new);
    e1 = o_new + n;
  } else {
    e0 = o_new;
    e1 = std::min(o, o_new + n);
  }
  const size_t stride[3] = {size_t(d[1]) * d[2], size_t(d[2]), 1};
  // the other two axes, the one with the larger stride outside: a slab is then
  // one run (x), d0 runs (y) or d0*d1 cells (z) in storage
  const int a1 = axis == 0 ? 1 : 0, a2 = axis == 2 ? 1 : 2;
  const double c = opt_.cell_size_m;
  // lattice index of the cell at storage coordinate j along axis a (a != axis)
  auto lattice = [&](int a, int j) { return origin_idx_[a] + positiveMod(long(j) - origin_idx_[a], d[a]); };
  std::vector<std::pair<size_t, Idx3>> entering;  // (storage, new global) for seeding
  for (long ge = e0; ge < e1; ++ge) {
    const long g_old = o + positiveMod(ge - o, n);
    const size_t base = positiveMod(g_old, n) * stride[axis];
    for (int j = 0; j < d[a1]; ++j) {
      const size_t bj = base + j * stride[a1];
      const size_t run = d[a2], step = stride[a2];
      Cell* cell = cell_.data() + bj;
      // the cells that carry evidence leave through the callback first; then the value is cleared,
      // the flags but kListed (a listed cell stays listed: once)
      if (!evict && step == 1) {  // only counted: loops that vectorize
        size_t nonzero = 0;
        for (size_t k = 0; k < run; ++k) nonzero += cell[k].value != 0;
        stats_.cells_evicted += nonzero;
        for (size_t k = 0; k < run; ++k) cell[k] = Cell{uint8_t(cell[k].flags & kListed), 0, 0};
      } else if (!evict) {  // a strided run (a z slab: each cell on a line of its own), one pass
        size_t nonzero = 0;
        for (size_t k = 0; k < run; ++k) {
          Cell& x = cell[k * step];
          nonzero += x.value != 0;
          x = Cell{uint8_t(x.flags & kListed), 0, 0};
        }
        stats_.cells_evicted += nonzero;
      } else {
        // one pass over the run, so that each cell is touched once
        for (size_t k = 0; k < run; ++k) {
          Cell& x = cell[k * step];
          if (x.value != 0) {
            ++stats_.cells_evicted;
            if (evict) {
              Idx3 g;
              g[axis] = static_cast<int>(g_old);
              g[a1] = lattice(a1, j);
              g[a2] = lattice(a2, static_cast<int>(k));
              const Vec3 lo = anchor_ + c * Vec3(g[0], g[1], g[2]);
              evict({lo, lo + Vec3::Constant(c)}, x.value, (x.flags & kChanged) != 0);
            }
          }
          x = Cell{uint8_t(x.flags & kListed), 0, 0};
        }
      }
      if (prior_used_) {
        int32_t* pr = prior_.data() + bj;
        if (step == 1)
          std::fill_n(pr, run, 0);
        else
          for (size_t k = 0; k < run; ++k) pr[k * step] = 0;
      }
      if (seed)
        for (size_t k = 0; k < run; ++k) {
          Idx3 g;
          g[axis] = static_cast<int>(ge);
          g[a1] = lattice(a1, j);
          g[a2] = lattice(a2, static_cast<int>(k));
          entering.emplace_back(bj + k * step, g);
        }
    }
  }
  origin_idx_[axis] = static_cast<int>(o_new);
  if (!entering.empty()) prior_used_ = true;
  // a-priori knowledge goes to the prior layer, never into the own evidence
  for (const auto& [st, g] : entering) {
    const Vec3 lo = anchor_ + c * Vec3(g[0], g[1], g[2]);
    prior_[st] = seed({lo, lo + Vec3::Constant(c)});
  }
}

// ---- cell updates ---------------------------------------------------------

inline void LocalMap::applyMiss(size_t s) {
  if (opt_.rule == UpdateRule::kThesis) {
    cell_[s].value = saturatingAdd(cell_[s].value, opt_.miss_points);
  } else {
    cell_[s].value =
        static_cast<int16_t>(std::max(opt_.clamped.min, std::min(opt_.clamped.max, cell_[s].value + miss_)));
  }
  markChanged(s);
}

inline void LocalMap::applyHit(size_t s) {
  if (opt_.rule == UpdateRule::kThesis) {
    cell_[s].value = saturatingAdd(cell_[s].value, opt_.hit_points);
  } else {
    // a weighted (uncertain) hit strengthens an obstacle already there, never makes one
    if (!weighted_ || cell_[s].value > 0)
      cell_[s].value =
          static_cast<int16_t>(std::max(opt_.clamped.min, std::min(opt_.clamped.max, cell_[s].value + hit_)));
  }
  markChanged(s);
}

// The clamped rule's mark of a cell in this batch (free, or hit: the end point
// wins over free passes), branch-free: the index is always written, kept only
// when the cell is new to the batch (touched has room for that extra write).
// On plain pointers and a local count, so the traversal keeps them in registers.
inline void LocalMap::markBatch(Cell* cells, uint32_t* touched, size_t& tn, uint32_t s, uint8_t bit) {
  const uint8_t f = cells[s].flags;
  touched[tn] = s;
  tn += (f & (kBatchFree | kBatchHit | kBatchThrough | kBatchBehind)) == 0;
  cells[s].flags = f | bit | ((f & bit & kBatchHit) << 3);  // a hit on a hit: kBatchHit2
}

inline void LocalMap::visitFree(size_t s) {
  ++stats_.cell_visits;
  if (opt_.rule == UpdateRule::kThesis || opt_.clamped.mode == ClampedMode::kVisit)
    applyMiss(s);
  else
    markBatch(cell_.data(), touched_.data(), touched_n_, static_cast<uint32_t>(s), kBatchFree);
}

inline void LocalMap::visitHit(size_t s, int x, int y, int z) {
  ++stats_.cell_visits;
  if (opt_.rule == UpdateRule::kThesis)
    applyHit(s);
  else if (opt_.clamped.mode == ClampedMode::kVisit)
    confirmHit(static_cast<uint32_t>(s), x, y, z);
  else
    markBatch(cell_.data(), touched_.data(), touched_n_, static_cast<uint32_t>(s), kBatchHit);
}

void LocalMap::setWeight(double w) {
  w = std::isfinite(w) ? std::clamp(w, 0.0, 1.0) : 1.0;
  weighted_ = w < 1;
  hit_ = std::max<int32_t>(1, static_cast<int32_t>(std::lround(opt_.clamped.hit * w)));
  miss_ = std::min<int32_t>(-1, static_cast<int32_t>(std::lround(opt_.clamped.miss * w)));
  setMissWeights();
}

void LocalMap::setMissWeights() {
  const auto& c = opt_.clamped;
  const auto scaled = [&](double k) { return static_cast<int32_t>(std::lround(miss_ * k)); };
  visit_miss_[0] = scaled(c.near_weight);
  visit_miss_[1] = visit_miss_[3] = miss_;
  visit_miss_[2] = scaled(c.behind_weight);
}

void LocalMap::dropPending(uint32_t s) {
  cell_[s].flags &= static_cast<uint8_t>(~kPending);
  pending_seq_.erase(s);
}

void LocalMap::setTime(double t_s) {
  if (!std::isfinite(t_s)) return;
  if (t_s < now_s_) {
    // the clock stepped back: what waits is at most as old as now on the new clock
    for (auto& p : pending_) p.t_s = std::min(p.t_s, t_s);
  }
  now_s_ = t_s;
  const double w = opt_.clamped.confirm_s;
  while (!pending_.empty() && now_s_ - pending_.front().t_s > w) {
    const Pending& p = pending_.front();
    if (livePending(p)) {
      dropPending(p.storage);
      ++stats_.hits_unconfirmed;
    }
    pending_.pop_front();
  }
}

// kVisit: an end point at grid cell (cx, cy, cz), storage s. Applied when its
// cell or a neighbour holds an unconfirmed end point (both are applied: the
// second confirms the first) or an obstacle already; else it waits.
void LocalMap::confirmHit(uint32_t s, int cx, int cy, int cz) {
  // an end point on an uncertain pose only strengthens an obstacle already there (applyHit): it neither
  // waits nor confirms another, so it never makes one
  if (opt_.clamped.confirm_s <= 0 || weighted_) {
    applyHit(s);
    return;
  }
  const auto& n = opt_.dims;
  bool supported = false;
  uint32_t confirm[27];
  int nc = 0;
  for (int dx = -1; dx <= 1; ++dx) {
    const int x = cx + dx;
    if (unsigned(x) >= unsigned(n[0])) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      const int y = cy + dy;
      if (unsigned(y) >= unsigned(n[1])) continue;
      for (int dz = -1; dz <= 1; ++dz) {
        const int z = cz + dz;
        if (unsigned(z) >= unsigned(n[2])) continue;
        const uint32_t t = uint32_t(soff_[0][x] + soff_[1][y] + soff_[2][z]);
        const uint8_t f = cell_[t].flags;
        if (f & kPending) {
          supported = true;
          confirm[nc++] = t;
        } else if ((f & kObserved) && cell_[t].value > 0) {
          supported = true;
        }
      }
    }
  }
  if (!supported) {
    while (pending_.size() >= kMaxPending) {  // bounded: the oldest goes unconfirmed
      if (livePending(pending_.front())) {
        dropPending(pending_.front().storage);
        ++stats_.hits_unconfirmed;
      }
      pending_.pop_front();
    }
    cell_[s].flags |= kPending;
    const uint64_t seq = next_seq_++;
    pending_seq_[s] = seq;
    pending_.push_back({s, {origin_idx_[0] + cx, origin_idx_[1] + cy, origin_idx_[2] + cz}, now_s_, seq});
    return;
  }
  for (int i = 0; i < nc; ++i) {
    dropPending(confirm[i]);
    applyHit(confirm[i]);
    ++stats_.hits_confirmed;
  }
  applyHit(s);
}

void LocalMap::beginBatch() {
  if (opt_.rule != UpdateRule::kClamped) return;
  if (in_batch_) endBatch();
  touched_n_ = 0;
  in_batch_ = true;
}

void LocalMap::endBatch() {
  if (opt_.rule != UpdateRule::kClamped || !in_batch_) return;
  for (size_t i = 0; i < touched_n_; ++i) {
    const uint32_t s = touched_[i];
    const uint8_t f = cell_[s].flags;
    if ((f & kBatchHit2) || (f & (kBatchHit | kBatchThrough | kBatchBehind)) == kBatchHit)
      applyHit(s);  // (markChanged clears the batch bits)
    else
      applyMiss(s);
  }
  touched_n_ = 0;
  in_batch_ = false;
}

// ---- traversal --------------------------------------------------------------

namespace {
// Clips the segment u(t) = a + t (b - a), t in [0,1], to the box [0, dims).
// Returns false when it misses. Slab method (Kay & Kajiya).
bool clipSegment(const Vec3& a, const Vec3& b, const Idx3& dims, double& t0, double& t1) {
  t0 = 0.0;
  t1 = 1.0;
  const Vec3 d = b - a;
  for (int i = 0; i < 3; ++i) {
    if (d[i] == 0.0) {
      if (a[i] < 0.0 || a[i] >= dims[i]) return false;
      continue;
    }
    double ta = (0.0 - a[i]) / d[i];
    double tb = (double(dims[i]) - a[i]) / d[i];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

inline int clampCell(double v, int n) {
  return std::clamp(static_cast<int>(std::floor(v)), 0, n - 1);
}
}  // namespace

namespace {
// The start of an exact walk of the segment a -> b clipped to [t0, t1] (clipSegment), shared by
// the one-pass walk and the two-pass one's lanes so that both step from the same values. The
// stepping runs in 64-bit fixed point (t scaled by 2^58): integer compares and adds are one cycle
// each and select without branches, where doubles cost 3-4 cycles a step on the loop's critical
// path. Rounding is below 2^-58 per value, finer than the doubles' own accumulation error. t beyond
// 4 cannot matter (t1 <= 1 and every axis' first crossing is < 1 + its tdelta), so values are
// capped there before scaling.
struct WalkStart {
  int c[3];                        // the first cell
  int step[3];                     // +1, -1 or 0 along each axis
  int64_t tmax[3], tdelta[3];      // the next boundary's t and the t between boundaries, per axis
  int64_t end_t;                   // the segment's end
  int64_t through_t, behind_from;  // the pass kinds' bounds (queueExact)
  int last_kind;                   // the last cell's pass kind (its exit is end_t)
  bool end_inside;                 // the segment ends inside the grid
};

WalkStart walkStart(const Vec3& a, const Vec3& b, double t0, double t1, const Idx3& n, double near_t, double behind_t) {
  constexpr double kScale = 288230376151711744.0;  // 2^58
  auto fixed = [&](double t) { return static_cast<int64_t>(std::min(t, 4.0) * kScale); };
  WalkStart w;
  w.end_inside = t1 >= 1.0;
  const Vec3 d = b - a;
  const Vec3 p0 = a + t0 * d;
  for (int i = 0; i < 3; ++i) {
    w.c[i] = clampCell(p0[i], n[i]);
    double tmax, tdelta;
    if (d[i] > 0) {
      w.step[i] = 1;
      tdelta = 1.0 / d[i];
      tmax = (w.c[i] + 1 - a[i]) / d[i];
    } else if (d[i] < 0) {
      w.step[i] = -1;
      tdelta = -1.0 / d[i];
      tmax = (w.c[i] - a[i]) / d[i];
    } else {
      w.step[i] = 0;
      tdelta = tmax = std::numeric_limits<double>::infinity();
    }
    w.tmax[i] = fixed(tmax);
    w.tdelta[i] = fixed(tdelta);
  }
  w.end_t = fixed(t1);
  w.through_t = near_t <= 0 ? 0 : fixed(near_t);
  w.behind_from = behind_t <= 0 ? 0 : fixed(behind_t);
  w.last_kind = int(w.end_t < w.through_t) | (int(w.end_t >= w.behind_from) << 1);
  return w;
}

// Amanatides & Woo over the ring buffer: calls free_fn(storage) for every cell
// the clipped segment crosses but the last, and last_fn(storage, end_inside)
// for the last. Returns the number of cells visited (0: misses the grid).
//
// The step is branch-free: the axis of the nearest boundary is selected with
// compares and masks rather than a branch (which mispredicts on every
// diagonal ray), the storage index is read from per-axis offset tables (the
// ring's wrap costs nothing), and the only branches are the loop's exit tests.
template <class FreeFn, class LastFn>
size_t exactWalk(const Vec3& a, const Vec3& b, const Idx3& n, const int32_t* const off[3], double near_t,
                 double behind_t, FreeFn&& free_fn, LastFn&& last_fn) {
  double t0, t1;
  if (!clipSegment(a, b, n, t0, t1)) return 0;
  const WalkStart w = walkStart(a, b, t0, t1, n, near_t, behind_t);
  int64_t tx = w.tmax[0], ty = w.tmax[1], tz = w.tmax[2];
  const int64_t dx = w.tdelta[0], dy = w.tdelta[1], dz = w.tdelta[2];
  const int64_t end_t = w.end_t, through_t = w.through_t, behind_from = w.behind_from;
  int cx = w.c[0], cy = w.c[1], cz = w.c[2];
  const int sx = w.step[0], sy = w.step[1], sz = w.step[2];
  const unsigned nx = unsigned(n[0]), ny = unsigned(n[1]), nz = unsigned(n[2]);
  const int32_t *ox = off[0], *oy = off[1], *oz = off[2];
  uint32_t s = uint32_t(ox[cx] + oy[cy] + oz[cz]);
  size_t visits = 1;
  for (;;) {
    // the nearest boundary; ties go to z, then y (as x<y ? (x<z ? x : z) : (y<z ? y : z))
    const int64_t txy = std::min(tx, ty);
    const bool selz = tz <= txy;
    const int64_t tmin = selz ? tz : txy;
    if (tmin >= end_t) break;
    const bool sely = !selz & (ty <= tx);
    const bool selx = !selz & !sely;
    const int ncx = cx + (sx & -int(selx)), ncy = cy + (sy & -int(sely)), ncz = cz + (sz & -int(selz));
    if ((unsigned(ncx) >= nx) | (unsigned(ncy) >= ny) | (unsigned(ncz) >= nz)) break;  // numerical guard
    if constexpr (std::is_same_v<decltype(free_fn(s, 0)), bool>) {
      if (!free_fn(s, int(tmin < through_t) | (int(tmin >= behind_from) << 1))) return visits;  // stopped
    } else {
      free_fn(s, int(tmin < through_t) | (int(tmin >= behind_from) << 1));
    }
    cx = ncx;
    cy = ncy;
    cz = ncz;
    tx += dx & -int64_t(selx);
    ty += dy & -int64_t(sely);
    tz += dz & -int64_t(selz);
    s = uint32_t(ox[cx] + oy[cy] + oz[cz]);
    ++visits;
  }
  // the last cell's pass kind, for a segment that leaves the grid there (its exit is at end_t)
  last_fn(s, w.end_inside, cx, cy, cz, w.last_kind);
  return visits;
}
}  // namespace

// ---- the exact walk in two passes, several rays at a time ---------------------
//
// Pass 1 steps a group of rays through the grid together, one SIMD lane each, and writes every cell
// it enters (its storage index); it touches no cell, so its whole state stays in
// registers, and one loop-carried chain of compares and adds (~8 cycles a step) serves 4 or 8 rays.
// Pass 2 then updates each ray's cells, ray by ray in the order they came, so the map is the one
// the rays walked one at a time would leave (the first pass reads nothing that the second writes).
// The cells, their order and their pass kinds are exactWalk's: a lane whose walk would leave the
// grid through rounding (exactWalk's numerical guard) is flagged, and that ray is walked by
// exactWalk instead.

struct LocalMap::WalkCells {
  size_t n = 0;   // cells (>= 1)
  size_t k1 = 0;  // cells [0, k1): kind 1 (goes on); [k1, k2): kind2; [k2, n - 1): kind 2 (behind)
  size_t k2 = 0;
  int kind2 = 0;      // 0 (near), or 3 when the pass that goes on outlasts the one ending behind
  int last_kind = 0;  // the last cell's pass kind (its exit is the segment's end)
  bool end_inside = false;
  bool guard = false;          // the walk left the grid, or outran its bound: use exactWalk
  int cx = 0, cy = 0, cz = 0;  // the last cell
};

namespace {
constexpr int kMaxLanes = 8;
constexpr int kIdxBits = 21;  // the moves along each axis, packed in one int64 (21 bits each)
constexpr int64_t kIdxMask = (int64_t(1) << kIdxBits) - 1;

// A lane's storage offset along each axis steps by `inc` and wraps from `wrap_at` to `wrap_to`: the
// ring buffer's soff_ table, stepped instead of looked up (so a numerical overshoot reads nothing).
struct alignas(64) LaneSetup {
  int64_t tx[kMaxLanes], ty[kMaxLanes], tz[kMaxLanes], dx[kMaxLanes], dy[kMaxLanes], dz[kMaxLanes];
  int64_t end[kMaxLanes], e1[kMaxLanes], e2[kMaxLanes];
  int64_t off[3][kMaxLanes], inc[3][kMaxLanes], wrap_at[3][kMaxLanes], wrap_to[3][kMaxLanes];
};
struct alignas(64) LaneResult {
  int64_t moves[kMaxLanes], k1[kMaxLanes], k2[kMaxLanes], live[kMaxLanes];
};

// The first pass: steps every lane until its next boundary is at or past its end (at most `cap`
// steps), writing each lane's storage index after every step (a lane that has ended repeats its
// own): out[k * lanes + j] is lane j's k-th cell. One scalar version and two SIMD ones, which do the
// same integer operations lane by lane.
void walkLanes1(const LaneSetup& in, int64_t cap, uint32_t* out, LaneResult& res) {
  int64_t tx = in.tx[0], ty = in.ty[0], tz = in.tz[0];
  const int64_t dx = in.dx[0], dy = in.dy[0], dz = in.dz[0], end = in.end[0], e1 = in.e1[0], e2 = in.e2[0];
  int64_t ox = in.off[0][0], oy = in.off[1][0], oz = in.off[2][0];
  int64_t moves = 0, k1 = 0, k2 = 0;
  *out++ = uint32_t(ox + oy + oz);
  bool live = true;
  for (int64_t it = 0;; ++it) {
    // the nearest boundary; ties go to z, then y (exactWalk's order)
    const bool ylex = ty <= tx;
    const int64_t txy = ylex ? ty : tx;
    const bool selz = tz <= txy;
    const int64_t tmin = selz ? tz : txy;
    if (tmin >= end) {
      live = false;
      break;
    }
    if (it == cap) break;
    // branch-free (a branch mispredicts on every diagonal ray)
    const bool sely = !selz & ylex;
    const bool selx = !selz & !ylex;
    tx += dx & -int64_t(selx);
    ty += dy & -int64_t(sely);
    tz += dz & -int64_t(selz);
    ox += in.inc[0][0] & -int64_t(selx);
    oy += in.inc[1][0] & -int64_t(sely);
    oz += in.inc[2][0] & -int64_t(selz);
    ox = ox == in.wrap_at[0][0] ? in.wrap_to[0][0] : ox;
    oy = oy == in.wrap_at[1][0] ? in.wrap_to[1][0] : oy;
    oz = oz == in.wrap_at[2][0] ? in.wrap_to[2][0] : oz;
    moves += int64_t(selx) | (int64_t(sely) << kIdxBits) | (int64_t(selz) << (2 * kIdxBits));
    k1 += tmin < e1;
    k2 += tmin < e2;
    *out++ = uint32_t(ox + oy + oz);
  }
  res.moves[0] = moves;
  res.k1[0] = k1;
  res.k2[0] = k2;
  res.live[0] = live;
}

#if defined(__x86_64__) && defined(__GNUC__)
__attribute__((target("avx2"))) void walkLanes4(const LaneSetup& in, int64_t cap, uint32_t* out, LaneResult& res) {
#define HELIMAP_LD(p) _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p))
  __m256i tx = HELIMAP_LD(in.tx), ty = HELIMAP_LD(in.ty), tz = HELIMAP_LD(in.tz);
  const __m256i dx = HELIMAP_LD(in.dx), dy = HELIMAP_LD(in.dy), dz = HELIMAP_LD(in.dz);
  const __m256i end = HELIMAP_LD(in.end), e1 = HELIMAP_LD(in.e1), e2 = HELIMAP_LD(in.e2);
  __m256i ox = HELIMAP_LD(in.off[0]), oy = HELIMAP_LD(in.off[1]), oz = HELIMAP_LD(in.off[2]);
  const __m256i ix = HELIMAP_LD(in.inc[0]), iy = HELIMAP_LD(in.inc[1]), iz = HELIMAP_LD(in.inc[2]);
  const __m256i ax = HELIMAP_LD(in.wrap_at[0]), ay = HELIMAP_LD(in.wrap_at[1]), az = HELIMAP_LD(in.wrap_at[2]);
  const __m256i wx = HELIMAP_LD(in.wrap_to[0]), wy = HELIMAP_LD(in.wrap_to[1]), wz = HELIMAP_LD(in.wrap_to[2]);
#undef HELIMAP_LD
  const __m256i ones = _mm256_set1_epi64x(-1);
  const __m256i mx = _mm256_set1_epi64x(1), my = _mm256_set1_epi64x(int64_t(1) << kIdxBits),
                mz = _mm256_set1_epi64x(int64_t(1) << (2 * kIdxBits));
  // the low 32 bits of each 64-bit lane, packed into 128 bits
  const __m256i pick = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
  auto store = [&](uint32_t * o, __m256i v) __attribute__((target("avx2"))) {
    _mm_storeu_si128(reinterpret_cast<__m128i*>(o), _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(v, pick)));
  };
  __m256i moves = _mm256_setzero_si256(), k1 = moves, k2 = moves, act = ones;
  store(out, _mm256_add_epi64(_mm256_add_epi64(ox, oy), oz));
  out += 4;
  for (int64_t it = 0;; ++it) {
    const __m256i ylex = _mm256_xor_si256(_mm256_cmpgt_epi64(ty, tx), ones);  // ty <= tx
    const __m256i txy = _mm256_blendv_epi8(tx, ty, ylex);
    const __m256i selz0 = _mm256_xor_si256(_mm256_cmpgt_epi64(tz, txy), ones);  // tz <= txy
    const __m256i tmin = _mm256_blendv_epi8(txy, tz, selz0);
    act = _mm256_cmpgt_epi64(end, tmin);
    if (_mm256_movemask_pd(_mm256_castsi256_pd(act)) == 0 || it == cap) break;
    const __m256i selz = _mm256_and_si256(selz0, act);
    const __m256i sely = _mm256_andnot_si256(selz0, _mm256_and_si256(ylex, act));
    const __m256i selx = _mm256_andnot_si256(selz0, _mm256_andnot_si256(ylex, act));
    tx = _mm256_add_epi64(tx, _mm256_and_si256(dx, selx));
    ty = _mm256_add_epi64(ty, _mm256_and_si256(dy, sely));
    tz = _mm256_add_epi64(tz, _mm256_and_si256(dz, selz));
    ox = _mm256_add_epi64(ox, _mm256_and_si256(ix, selx));
    oy = _mm256_add_epi64(oy, _mm256_and_si256(iy, sely));
    oz = _mm256_add_epi64(oz, _mm256_and_si256(iz, selz));
    ox = _mm256_blendv_epi8(ox, wx, _mm256_cmpeq_epi64(ox, ax));
    oy = _mm256_blendv_epi8(oy, wy, _mm256_cmpeq_epi64(oy, ay));
    oz = _mm256_blendv_epi8(oz, wz, _mm256_cmpeq_epi64(oz, az));
    moves = _mm256_add_epi64(moves,
                             _mm256_or_si256(_mm256_and_si256(selx, mx),
                                             _mm256_or_si256(_mm256_and_si256(sely, my), _mm256_and_si256(selz, mz))));
    k1 = _mm256_sub_epi64(k1, _mm256_cmpgt_epi64(e1, tmin));
    k2 = _mm256_sub_epi64(k2, _mm256_cmpgt_epi64(e2, tmin));
    store(out, _mm256_add_epi64(_mm256_add_epi64(ox, oy), oz));
    out += 4;
  }
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(res.moves), moves);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(res.k1), k1);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(res.k2), k2);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(res.live), act);
}

__attribute__((target("avx512f"))) void walkLanes8(const LaneSetup& in, int64_t cap, uint32_t* out, LaneResult& res) {
  __m512i tx = _mm512_loadu_si512(in.tx), ty = _mm512_loadu_si512(in.ty), tz = _mm512_loadu_si512(in.tz);
  const __m512i dx = _mm512_loadu_si512(in.dx), dy = _mm512_loadu_si512(in.dy), dz = _mm512_loadu_si512(in.dz);
  const __m512i end = _mm512_loadu_si512(in.end), e1 = _mm512_loadu_si512(in.e1), e2 = _mm512_loadu_si512(in.e2);
  __m512i ox = _mm512_loadu_si512(in.off[0]), oy = _mm512_loadu_si512(in.off[1]), oz = _mm512_loadu_si512(in.off[2]);
  const __m512i ix = _mm512_loadu_si512(in.inc[0]), iy = _mm512_loadu_si512(in.inc[1]),
                iz = _mm512_loadu_si512(in.inc[2]);
  const __m512i ax = _mm512_loadu_si512(in.wrap_at[0]), ay = _mm512_loadu_si512(in.wrap_at[1]),
                az = _mm512_loadu_si512(in.wrap_at[2]);
  const __m512i wx = _mm512_loadu_si512(in.wrap_to[0]), wy = _mm512_loadu_si512(in.wrap_to[1]),
                wz = _mm512_loadu_si512(in.wrap_to[2]);
  const __m512i one = _mm512_set1_epi64(1), my = _mm512_set1_epi64(int64_t(1) << kIdxBits),
                mz = _mm512_set1_epi64(int64_t(1) << (2 * kIdxBits));
  __m512i moves = _mm512_setzero_si512(), k1 = moves, k2 = moves;
  __mmask8 act = 0xff;
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out),
                      _mm512_maskz_cvtepi64_epi32(0xff, _mm512_add_epi64(_mm512_add_epi64(ox, oy), oz)));
  out += 8;
  for (int64_t it = 0;; ++it) {
    const __mmask8 ylex = _mm512_cmple_epi64_mask(ty, tx);
    const __m512i txy = _mm512_mask_blend_epi64(ylex, tx, ty);
    const __mmask8 selz0 = _mm512_cmple_epi64_mask(tz, txy);
    const __m512i tmin = _mm512_mask_blend_epi64(selz0, txy, tz);
    act = _mm512_cmplt_epi64_mask(tmin, end);
    if (act == 0 || it == cap) break;
    const __mmask8 selz = selz0 & act;
    const __mmask8 sely = ~selz0 & ylex & act;
    const __mmask8 selx = ~selz0 & ~ylex & act;
    tx = _mm512_mask_add_epi64(tx, selx, tx, dx);
    ty = _mm512_mask_add_epi64(ty, sely, ty, dy);
    tz = _mm512_mask_add_epi64(tz, selz, tz, dz);
    ox = _mm512_mask_add_epi64(ox, selx, ox, ix);
    oy = _mm512_mask_add_epi64(oy, sely, oy, iy);
    oz = _mm512_mask_add_epi64(oz, selz, oz, iz);
    ox = _mm512_mask_mov_epi64(ox, _mm512_cmpeq_epi64_mask(ox, ax), wx);
    oy = _mm512_mask_mov_epi64(oy, _mm512_cmpeq_epi64_mask(oy, ay), wy);
    oz = _mm512_mask_mov_epi64(oz, _mm512_cmpeq_epi64_mask(oz, az), wz);
    moves = _mm512_mask_add_epi64(moves, selx, moves, one);
    moves = _mm512_mask_add_epi64(moves, sely, moves, my);
    moves = _mm512_mask_add_epi64(moves, selz, moves, mz);
    k1 = _mm512_mask_add_epi64(k1, _mm512_cmplt_epi64_mask(tmin, e1), k1, one);
    k2 = _mm512_mask_add_epi64(k2, _mm512_cmplt_epi64_mask(tmin, e2), k2, one);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out),
                        _mm512_maskz_cvtepi64_epi32(0xff, _mm512_add_epi64(_mm512_add_epi64(ox, oy), oz)));
    out += 8;
  }
  _mm512_storeu_si512(res.moves, moves);
  _mm512_storeu_si512(res.k1, k1);
  _mm512_storeu_si512(res.k2, k2);
  _mm512_storeu_si512(res.live, _mm512_maskz_mov_epi64(act, _mm512_set1_epi64(1)));
}
#endif

int bestLanes() {
#if defined(__x86_64__) && defined(__GNUC__)
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return 8;
  if (__builtin_cpu_supports("avx2")) return 4;
#endif
  return 1;
}
const int kBestLanes = bestLanes();
int forced_lanes = 0;  // 0: kBestLanes; -1: one pass (exactWalk)

int lanesNow() {
  return forced_lanes > 0 ? std::min(forced_lanes, kBestLanes) : forced_lanes < 0 ? 1 : kBestLanes;
}

void runLanes(int lanes, const LaneSetup& in, int64_t cap, uint32_t* out, LaneResult& res) {
#if defined(__x86_64__) && defined(__GNUC__)
  if (lanes == 8) return walkLanes8(in, cap, out, res);
  if (lanes == 4) return walkLanes4(in, cap, out, res);
#endif
  walkLanes1(in, cap, out, res);
}

struct LaneInfo {
  bool end_inside = false;
  int kind2 = 0, last_kind = 0;
};
// A lane's setup (exactWalk's, in the same fixed point).
// t0, t1: the segment clipped to the grid (clipSegment).
void setupLane(const Vec3& a, const Vec3& b, double t0, double t1, const Idx3& n, const std::vector<int32_t> (&soff)[3],
               double near_t, double behind_t, int j, LaneSetup& ls, LaneInfo& w, int c[3], bool fwd[3]) {
  const WalkStart st = walkStart(a, b, t0, t1, n, near_t, behind_t);
  const int64_t stride[3] = {int64_t(n[1]) * n[2], n[2], 1};
  for (int i = 0; i < 3; ++i) {
    c[i] = st.c[i];
    fwd[i] = st.step[i] >= 0;
    ls.off[i][j] = soff[i][size_t(c[i])];
    ls.inc[i][j] = fwd[i] ? stride[i] : -stride[i];
    ls.wrap_at[i][j] = fwd[i] ? n[i] * stride[i] : -stride[i];
    ls.wrap_to[i][j] = fwd[i] ? 0 : (n[i] - 1) * stride[i];
  }
  ls.tx[j] = st.tmax[0];
  ls.ty[j] = st.tmax[1];
  ls.tz[j] = st.tmax[2];
  ls.dx[j] = st.tdelta[0];
  ls.dy[j] = st.tdelta[1];
  ls.dz[j] = st.tdelta[2];
  ls.end[j] = st.end_t;
  ls.e1[j] = std::min({st.through_t, st.behind_from, st.end_t});
  ls.e2[j] = std::min(std::max(st.through_t, st.behind_from), st.end_t);
  w.end_inside = st.end_inside;
  w.kind2 = st.through_t > st.behind_from ? 3 : 0;
  w.last_kind = st.last_kind;
}

// A lane that walks nothing (a partial group's rest).
void idleLane(int j, LaneSetup& ls) {
  ls.end[j] = ls.e1[j] = ls.e2[j] = 0;
  ls.tx[j] = ls.ty[j] = ls.tz[j] = 1;
  for (int i = 0; i < 3; ++i) ls.off[i][j] = ls.inc[i][j] = ls.wrap_at[i][j] = ls.wrap_to[i][j] = 0;
}
}  // namespace

int LocalMap::walkLanes() {
  return lanesNow();
}

void LocalMap::forceWalkLanes(int lanes) {
  forced_lanes = lanes == 8 || lanes == 4 || lanes == 1 || lanes == -1 ? lanes : 0;
}

bool LocalMap::queueExact(const Vec3& wa, const Vec3& wb, bool hit) {
  const double inv = 1.0 / opt_.cell_size_m;
  const Vec3 o = origin();
  ExactRay r;
  r.a = (wa - o) * inv;
  r.b = (wb - o) * inv;
  r.hit = hit;
  if (!clipSegment(r.a, r.b, opt_.dims, r.t0, r.t1)) {
    ++stats_.outside_grid;
    return false;
  }
  if (opt_.rule == UpdateRule::kThesis) {
    r.near_t = r.behind_t = 0.0;
  } else {
    // the clamped rule's pass kinds: a pass leaving its cell before near_t goes on (a miss goes on
    // throughout), one leaving it after behind_t ends just behind it
    const double len_m = (wb - wa).norm();
    const double guard = opt_.clamped.pass_through_m;
    r.near_t = !hit ? 2.0 : guard < 0 || len_m <= guard ? 0.0 : 1.0 - guard / len_m;
    const double u = opt_.clamped.end_uncertainty_m;
    r.behind_t = !hit || u <= 0 ? 2.0 : std::max(0.0, 1.0 - u / std::max(len_m, 1e-9));
  }
  exact_q_.push_back(r);
  if (exact_q_.size() >= size_t(lanesNow())) flushExact();
  return true;
}

void LocalMap::flushExact() {
  if (exact_q_.empty()) return;
  if (forced_lanes < 0) {  // one pass (exactWalk), the oracle of the tests
    WalkCells fused;
    fused.guard = true;
    for (const auto& r : exact_q_) applyExact(r, fused, nullptr, 0);
    exact_q_.clear();
    return;
  }
  const int lanes = exact_q_.size() == 1 ? 1 : std::clamp(lanesNow(), 1, kMaxLanes);
  const auto& n = opt_.dims;
  LaneSetup ls{};
  LaneResult res;
  WalkCells w[kMaxLanes];
  int c0[kMaxLanes][3];
  bool fwd[kMaxLanes][3];
  const size_t cap = static_cast<size_t>(n[0]) + n[1] + n[2] + 4;  // steps the buffer holds
  for (size_t begin = 0; begin < exact_q_.size(); begin += size_t(lanes)) {
    const int count = int(std::min(exact_q_.size() - begin, size_t(lanes)));
    for (int j = 0; j < lanes; ++j) {
      w[j] = WalkCells{};
      if (j >= count) {
        idleLane(j, ls);
        continue;
      }
      const ExactRay& r = exact_q_[begin + size_t(j)];
      LaneInfo info;
      setupLane(r.a, r.b, r.t0, r.t1, n, soff_, r.near_t, r.behind_t, j, ls, info, c0[j], fwd[j]);
      w[j].end_inside = info.end_inside;
      w[j].kind2 = info.kind2;
      w[j].last_kind = info.last_kind;
    }
    walk_idx_.resize((cap + 1) * size_t(lanes));  // (a no-op but for the first group)
    runLanes(lanes, ls, int64_t(cap), walk_idx_.data(), res);
    for (int j = 0; j < count; ++j) {
      WalkCells& x = w[j];
      x.k1 = size_t(res.k1[j]);
      x.k2 = size_t(res.k2[j]);
      int cf[3];
      x.n = 1;
      for (int i = 0; i < 3; ++i) {
        const int64_t moved = (res.moves[j] >> (i * kIdxBits)) & kIdxMask;
        x.n += size_t(moved);
        cf[i] = fwd[j][i] ? c0[j][i] + int(moved) : c0[j][i] - int(moved);
      }
      x.cx = cf[0];
      x.cy = cf[1];
      x.cz = cf[2];
      // every axis moves one way, so every cell was inside when the last one is
      x.guard = res.live[j] != 0 || unsigned(cf[0]) >= unsigned(n[0]) || unsigned(cf[1]) >= unsigned(n[1]) ||
                unsigned(cf[2]) >= unsigned(n[2]);
    }
    for (int j = 0; j < count; ++j) applyExact(exact_q_[begin + size_t(j)], w[j], walk_idx_.data() + j, size_t(lanes));
  }
  exact_q_.clear();
}

void LocalMap::applyExact(const ExactRay& r, const WalkCells& w, const uint32_t* idx, size_t stride) {
  size_t visits;
  const WalkCells* wp = w.guard ? nullptr : &w;
  if (opt_.rule == UpdateRule::kThesis)
    visits = applyThesis(r, wp, idx, stride);
  else if (opt_.clamped.mode == ClampedMode::kBatch)
    visits = applyBatch(r, wp, idx, stride);
  else if (!r.hit && opt_.clamped.miss_stops_at_obstacle)
    visits = applyVisit<true>(r, wp, idx, stride);
  else
    visits = applyVisit<false>(r, wp, idx, stride);
  stats_.cell_visits += visits;  // (a ray that misses the grid was counted by queueExact, never queued)
}

namespace {
// The storage index of the k-th cell of a first-pass walk.
struct CellOf {
  const uint32_t* idx;
  size_t stride;
  uint32_t operator()(size_t k) const { return idx[k * stride]; }
};
}  // namespace

size_t LocalMap::applyThesis(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride) {
  // on locals (see applyVisit): the flag stores would otherwise reload every member each step
  Cell* const cells = cell_.data();
  uint32_t* const list = changed_list_.data();
  size_t listed = changed_n_;
  const int32_t miss = opt_.miss_points, hit_pts = opt_.hit_points;
  auto add = [&](uint32_t s, int32_t d) {
    cells[s].value = saturatingAdd(cells[s].value, d);
    markListed(cells, list, listed, s, 0);
  };
  size_t visits;
  if (w) {
    const CellOf cell{idx, stride};
    for (size_t i = 0; i + 1 < w->n; ++i) add(cell(i), miss);
    add(cell(w->n - 1), r.hit && w->end_inside ? hit_pts : miss);
    visits = w->n;
  } else {
    const int32_t* const off[3] = {soff_[0].data(), soff_[1].data(), soff_[2].data()};
    visits = exactWalk(
        r.a, r.b, opt_.dims, off, 0.0, 0.0, [&](uint32_t s, int) { add(s, miss); },
        [&](uint32_t s, bool inside, int, int, int, int) { add(s, r.hit && inside ? hit_pts : miss); });
  }
  changed_n_ = listed;
  return visits;
}

// kStop: a ray without a return whose pass stops at the first obstacle (miss_stops_at_obstacle); the
// walk of every other ray has no exit but its end. w null: the ray the first pass flagged, walked
// in one pass (exactWalk).
template <bool kStop>
size_t LocalMap::applyVisit(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride) {
  // a pass counts its kind's share of a miss (kind: 1 = goes on, 2 = ends just behind, 0 = near)
  const int32_t lo = opt_.clamped.min;
  const int32_t vm[4] = {visit_miss_[0], visit_miss_[1], visit_miss_[2], visit_miss_[3]};
  // The loop works on locals: every flag store is a byte store, which may alias anything, so
  // through members each step would reload the arrays and the list's count (a store-to-load chain
  // through memory). changed_n_ is written back before a member function runs and at the end.
  Cell* const cells = cell_.data();
  uint32_t* const list = changed_list_.data();
  size_t listed = changed_n_;
  const uint8_t keep = keep_;
  // one pass of share m; false: an obstacle a ray without a return stops at (the obstacle counts
  // the miss, what lies behind it does not: the beam may have ended there on a surface that sent
  // nothing back)
  auto pass = [&](uint32_t s, int32_t m) {
    if (m == 0) return true;
    const int32_t v = cells[s].value;
    cells[s].value = static_cast<int16_t>(std::max(lo, v + m));
    markListed(cells, list, listed, s, keep);
    return v <= 0;
  };
  // the last cell: an end point; a ray without a return went on through it (a whole miss); a return
  // beyond the grid: the last cell is a pass like any other
  auto last = [&](uint32_t s, bool inside, int cx, int cy, int cz, int kind) {
    if (r.hit && inside) {
      changed_n_ = listed;
      confirmHit(s, cx, cy, cz);
      listed = changed_n_;
    } else {
      pass(s, !r.hit ? vm[1] : vm[kind]);
    }
  };
  if (!w) {
    const int32_t* const off[3] = {soff_[0].data(), soff_[1].data(), soff_[2].data()};
    const size_t visits = exactWalk(
        r.a, r.b, opt_.dims, off, r.near_t, r.behind_t,
        [&](uint32_t s, int kind) {
          if constexpr (kStop)
            return pass(s, vm[kind]);
          else
            pass(s, vm[kind]);
        },
        last);
    changed_n_ = listed;
    return visits;
  }
  const CellOf cell{idx, stride};
  // the cells but the last, phase by phase (one share of a miss each)
  const size_t bounds[4] = {0, w->k1, w->k2, w->n - 1};
  const int32_t ms[3] = {vm[1], vm[w->kind2], vm[2]};
  for (int ph = 0; ph < 3; ++ph) {
    const int32_t m = ms[ph];
    if (m == 0) continue;
    const size_t e = bounds[ph + 1];
    for (size_t i = bounds[ph]; i < e; ++i) {
      if constexpr (kStop) {
        if (!pass(cell(i), m)) {
          changed_n_ = listed;
          return i + 1;
        }
      } else {
        pass(cell(i), m);
      }
    }
  }
  last(cell(w->n - 1), w->end_inside, w->cx, w->cy, w->cz, w->last_kind);
  changed_n_ = listed;
  return w->n;
}

size_t LocalMap::applyBatch(const ExactRay& r, const WalkCells* w, const uint32_t* idx, size_t stride) {
  Cell* flags = cell_.data();
  uint32_t* touched = touched_.data();
  size_t tn = touched_n_;
  // kind: 1 = goes on (through), 2 = ends just behind, 0 = near
  static constexpr uint8_t kPass[4] = {kBatchFree, kBatchThrough, kBatchBehind, kBatchThrough};
  // the last cell: an end point; a ray without a return that leaves the grid goes on through it;
  // one that ends inside ends at the sensor's reach, which says nothing beyond (near)
  auto last_bit = [&](bool inside) -> uint8_t {
    return (r.hit && inside) ? kBatchHit : (!r.hit && !inside ? kBatchThrough : kBatchFree);
  };
  size_t visits;
  if (w) {
    const CellOf cell{idx, stride};
    const size_t bounds[4] = {0, w->k1, w->k2, w->n - 1};
    const uint8_t bits[3] = {kPass[1], kPass[w->kind2], kPass[2]};
    for (int ph = 0; ph < 3; ++ph)
      for (size_t i = bounds[ph]; i < bounds[ph + 1]; ++i) markBatch(flags, touched, tn, cell(i), bits[ph]);
    markBatch(flags, touched, tn, cell(w->n - 1), last_bit(w->end_inside));
    visits = w->n;
  } else {
    const int32_t* const off[3] = {soff_[0].data(), soff_[1].data(), soff_[2].data()};
    visits = exactWalk(
        r.a, r.b, opt_.dims, off, r.near_t, r.behind_t,
        [&](uint32_t s, int kind) { markBatch(flags, touched, tn, s, kPass[kind]); },
        [&](uint32_t s, bool inside, int, int, int, int) { markBatch(flags, touched, tn, s, last_bit(inside)); });
  }
  touched_n_ = tn;
  return visits;
}

namespace {
// Appendix C.8 (Heckbert / Pendleton 3D Bresenham) over grid indices; calls
// free_fn for every point but the last, which is returned for the caller.
template <class F>
void bresenham3d(int x1, int y1, int z1, int x2, int y2, int z2, F&& free_fn) {
  const int dx = x2 - x1, dy = y2 - y1, dz = z2 - z1;
  const int ax = std::abs(dx) << 1, ay = std::abs(dy) << 1, az = std::abs(dz) << 1;
  const int sx = (dx > 0) - (dx < 0), sy = (dy > 0) - (dy < 0), sz = (dz > 0) - (dz < 0);
  int x = x1, y = y1, z = z1;
  if (ax >= std::max(ay, az)) {
    int yd = ay - (ax >> 1), zd = az - (ax >> 1);
    for (;;) {
      if (x == x2) return;
      free_fn(x, y, z);
      if (yd >= 0) {
        y += sy;
        yd -= ax;
      }
      if (zd >= 0) {
        z += sz;
        zd -= ax;
      }
      x += sx;
      yd += ay;
      zd += az;
    }
  } else if (ay >= std::max(ax, az)) {
    int xd = ax - (ay >> 1), zd = az - (ay >> 1);
    for (;;) {
      if (y == y2) return;
      free_fn(x, y, z);
      if (xd >= 0) {
        x += sx;
        xd -= ay;
      }
      if (zd >= 0) {
        z += sz;
        zd -= ay;
      }
      y += sy;
      xd += ax;
      zd += az;
    }
  } else {
    int xd = ax - (az >> 1), yd = ay - (az >> 1);
    for (;;) {
      if (z == z2) return;
      free_fn(x, y, z);
      if (xd >= 0) {
        x += sx;
        xd -= az;
      }
      if (yd >= 0) {
        y += sy;
        yd -= az;
      }
      z += sz;
      xd += ax;
      yd += ay;
    }
  }
}
}  // namespace

void LocalMap::traceBresenham(const Vec3& wa, const Vec3& wb, bool hit) {
  const double inv = 1.0 / opt_.cell_size_m;
  const Vec3 o = origin();
  const Vec3 a = (wa - o) * inv;
  const Vec3 b = (wb - o) * inv;
  double t0, t1;
  if (!clipSegment(a, b, opt_.dims, t0, t1)) {
    ++stats_.outside_grid;
    return;
  }
  const bool end_inside = t1 >= 1.0;
  const Vec3 pa = a + t0 * (b - a), pb = a + t1 * (b - a);
  const auto& n = opt_.dims;
  const int x1 = clampCell(pa[0], n[0]), y1 = clampCell(pa[1], n[1]), z1 = clampCell(pa[2], n[2]);
  const int x2 = clampCell(pb[0], n[0]), y2 = clampCell(pb[1], n[1]), z2 = clampCell(pb[2], n[2]);
  const int32_t *ox = soff_[0].data(), *oy = soff_[1].data(), *oz = soff_[2].data();
  bresenham3d(x1, y1, z1, x2, y2, z2, [&](int x, int y, int z) { visitFree(size_t(ox[x]) + oy[y] + oz[z]); });
  const size_t s = size_t(ox[x2]) + oy[y2] + oz[z2];
  if (hit && end_inside)
    visitHit(s, x2, y2, z2);
  else
    visitFree(s);
}

void LocalMap::traceThesis(const Vec3& before, const Vec3& dir, double range, bool clip_in) {
  // Appendix C.9 + C.6, literally (units: those of the options). Cells outside
  // the grid are skipped: the thesis would write out of bounds.
  const double cs = opt_.cell_size_m;
  const auto& n = opt_.dims;
  const int hx = thesisRound((before[0] - 0.5) / cs);
  const int hy = thesisRound((before[1] - 0.5) / cs);
  const int hz = thesisRound((before[2] - 0.5) / cs);
  int clip = clip_in ? 1 : 0;
  double x = (offset_[0] + range * dir[0]) / cs;
  double y = (offset_[1] + range * dir[1]) / cs;
  double z = (offset_[2] + range * dir[2]) / cs;
  // map_clip_line3d (C.6)
  if (x < 0) {
    y += (0 - x) * dir[1] / dir[0];
    z += (0 - x) * dir[2] / dir[0];
    x = 0;
    clip = 1;
  } else if (x >= n[0]) {
    y += (n[0] - x) * dir[1] / dir[0];
    z += (n[0] - x) * dir[2] / dir[0];
    x = n[0] - 1;
    clip = 1;
  }
  if (y < 0) {
    x += (0 - y) * dir[0] / dir[1];
    z += (0 - y) * dir[2] / dir[1];
    y = 0;
    clip = 1;
  } else if (y >= n[1]) {
    x += (n[1] - y) * dir[0] / dir[1];
    z += (n[1] - y) * dir[2] / dir[1];
    y = n[1] - 1;
    clip = 1;
  }
  if (z < 0) {
    x += (0 - z) * dir[0] / dir[2];
    y += (0 - z) * dir[1] / dir[2];
    z = 0;
    clip = 1;
  } else if (z >= n[2]) {
    x += (n[2] - z) * dir[0] / dir[2];
    y += (n[2] - z) * dir[1] / dir[2];
    z = n[2] - 1;
    clip = 1;
  }
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return;
  const int xi = thesisRound(x - 0.5), yi = thesisRound(y - 0.5), zi = thesisRound(z - 0.5);
  auto inside = [&](int a, int b, int c) { return a >= 0 && a < n[0] && b >= 0 && b < n[1] && c >= 0 && c < n[2]; };
  bresenham3d(hx, hy, hz, xi, yi, zi, [&](int a, int b, int c) {
    if (inside(a, b, c)) visitFree(storageIndex({a, b, c}));
  });
  if (!inside(xi, yi, zi)) return;
  if (!clip)
    visitHit(storageIndex({xi, yi, zi}), xi, yi, zi);
  else
    visitFree(storageIndex({xi, yi, zi}));
}

void LocalMap::insertSegment(const Vec3& origin_w, const Vec3& end_w, bool hit) {
  const RaySegment g{origin_w, end_w, hit};
  insertSegments({&g, 1});
}

void LocalMap::insertSegments(std::span<const RaySegment> segments) {
  if (!placed_) return;
  const bool own_batch = opt_.rule == UpdateRule::kClamped && !in_batch_;
  if (own_batch) beginBatch();
  for (const auto& g : segments) {
    if (!g.origin.allFinite() || !g.end.allFinite()) continue;
    if (opt_.traversal == Traversal::kExact)
      queueExact(g.origin, g.end, g.hit);
    else
      traceBresenham(g.origin, g.end, g.hit);
  }
  flushExact();
  if (own_batch) endBatch();
}

void LocalMap::integrate(std::span<const SensorSample> samples, const SensorLimits& lim,
                         std::span<SampleResult> results) {
  const bool own_batch = opt_.rule == UpdateRule::kClamped && !in_batch_;
  if (own_batch) beginBatch();
  for (size_t i = 0; i < samples.size(); ++i) {
    const SensorSample& s = samples[i];
    SampleResult r;
    if (!std::isfinite(s.azimuth_rad) || !std::isfinite(s.elevation_rad) ||
        (!s.no_return && !std::isfinite(s.range_m)) || !s.sensor_pose.position.allFinite() ||
        !s.sensor_pose.orientation.coeffs().allFinite() || !placed_) {
      r = SampleResult::kRejectedNonFinite;
      ++stats_.rejected_non_finite;
    } else if (s.azimuth_rad < lim.min_azimuth_rad || s.azimuth_rad > lim.max_azimuth_rad ||
               s.elevation_rad < lim.min_elevation_rad || s.elevation_rad > lim.max_elevation_rad) {
      r = SampleResult::kRejectedAngle;
      ++stats_.rejected_angle;
    } else if (!s.no_return && s.range_m < lim.min_range_m) {
      r = SampleResult::kRejectedRangeLow;
      ++stats_.rejected_range_low;
    } else {
      const bool miss = s.no_return || s.range_m >= lim.max_range_m;
      const double range = miss ? lim.max_range_m : s.range_m;
      const double ce = std::cos(s.elevation_rad);
      const Vec3 beam_sensor(ce * std::cos(s.azimuth_rad), ce * std::sin(s.azimuth_rad), std::sin(s.elevation_rad));
      const Vec3 dir = s.sensor_pose.orientation * beam_sensor;
      const Vec3 o = s.sensor_pose.position;
      const uint64_t outside_before = stats_.outside_grid;
      if (opt_.thesis_compat) {
        traceThesis(offset_before_move_, dir, range, miss);
      } else if (opt_.traversal == Traversal::kExact) {
        queueExact(o, o + range * dir, !miss);  // (a miss of the grid is counted now; the walk comes later)
      } else {
        traceBresenham(o, o + range * dir, !miss);
      }
      if (stats_.outside_grid != outside_before) {
        r = SampleResult::kOutsideGrid;
      } else if (miss) {
        r = SampleResult::kMiss;
        ++stats_.misses;
      } else {
        r = SampleResult::kHit;
        ++stats_.hits;
      }
    }
    if (i < results.size()) results[i] = r;
  }
  flushExact();
  if (own_batch) endBatch();
}

void LocalMap::forEachKnown(const std::function<void(const Idx3&, int32_t)>& f) const {
  const auto& n = opt_.dims;
  for (int x = 0; x < n[0]; ++x)
    for (int y = 0; y < n[1]; ++y)
      for (int z = 0; z < n[2]; ++z) {
        const int32_t v = at({x, y, z});
        if (v != 0) f({x, y, z}, v);
      }
}

void LocalMap::forEachChanged(const std::function<void(const Idx3&)>& f) const {
  const auto& n = opt_.dims;
  for (size_t i = 0; i < changed_n_; ++i) {
    const uint32_t s = changed_list_[i];
    if (!(cell_[s].flags & kChanged)) continue;  // left the grid since
    const int sx = static_cast<int>(s / (size_t(n[1]) * n[2])), sy = static_cast<int>((s / n[2]) % n[1]),
              sz = static_cast<int>(s % n[2]);
    f({positiveMod(long(sx) - origin_idx_[0], n[0]), positiveMod(long(sy) - origin_idx_[1], n[1]),
       positiveMod(long(sz) - origin_idx_[2], n[2])});
  }
}

void LocalMap::clearChanged() {
  for (size_t i = 0; i < changed_n_; ++i) cell_[changed_list_[i]].flags &= static_cast<uint8_t>(~(kChanged | kListed));
  changed_n_ = 0;
}

std::vector<CellBox> LocalMap::conglomerate(int32_t tol, bool only_observed, bool only_changed) const {
  const uint8_t need = only_changed ? 2 : (only_observed ? 1 : 0);
  const auto& n = opt_.dims;
  const size_t stride[3] = {size_t(n[1]) * n[2], size_t(n[2]), 1};
  // storage offsets per axis: storage(x, y, z) = off[0][x] + off[1][y] + off[2][z]
  std::vector<size_t> off[3];
  for (int a = 0; a < 3; ++a) {
    off[a].resize(n[a]);
    for (int i = 0; i < n[a]; ++i) off[a][i] = positiveMod(long(origin_idx_[a]) + i, n[a]) * stride[a];
  }
  auto st = [&](int x, int y, int z) { return off[0][x] + off[1][y] + off[2][z]; };
  auto li = [&](int x, int y, int z) { return (size_t(x) * n[1] + y) * n[2] + z; };
  // seeds in local order: every cell, or just the changed ones
  std::vector<uint32_t> seeds;
  if (only_changed) {
    seeds.reserve(changed_n_);
    const size_t cells = cell_.size();
    if (changed_n_ > cells / 512) {
      // many: in local order through a bitmap (n/64 words, no sort: the sort was 6 % of a replay)
      std::vector<uint64_t> bits((cells + 63) / 64, 0);
      forEachChanged([&](const Idx3& g) {
        const size_t l = li(g[0], g[1], g[2]);
        bits[l >> 6] |= uint64_t(1) << (l & 63);
      });
      for (size_t w = 0; w < bits.size(); ++w)
        for (uint64_t m = bits[w]; m != 0; m &= m - 1)
          seeds.push_back(static_cast<uint32_t>(w * 64 + size_t(std::countr_zero(m))));
    } else {
      forEachChanged([&](const Idx3& g) { seeds.push_back(static_cast<uint32_t>(li(g[0], g[1], g[2]))); });
      std::sort(seeds.begin(), seeds.end());
    }
  }
  std::vector<uint8_t> used(cell_.size(), 0);  // by local index
  std::vector<CellBox> out;
  auto grow = [&](int x, int y, int z) {
    if (used[li(x, y, z)]) return;
    const size_t s0 = st(x, y, z);
    const int32_t v0 = cell_[s0].value;
    if (v0 == 0 || (cell_[s0].flags & need) != need) return;
    auto ok = [&](int a, int b, int c) {
      if (used[li(a, b, c)]) return false;
      const size_t s = st(a, b, c);
      const int32_t v = cell_[s].value;
      if (v == 0 || (cell_[s].flags & need) != need) return false;
      return std::abs(int64_t(v) - v0) <= tol;
    };
    int z1 = z + 1;
    while (z1 < n[2] && ok(x, y, z1)) ++z1;
    int y1 = y + 1;
    for (; y1 < n[1]; ++y1) {
      bool all = true;
      for (int c = z; c < z1 && all; ++c) all = ok(x, y1, c);
      if (!all) break;
    }
    int x1 = x + 1;
    for (; x1 < n[0]; ++x1) {
      bool all = true;
      for (int b = y; b < y1 && all; ++b)
        for (int c = z; c < z1 && all; ++c) all = ok(x1, b, c);
      if (!all) break;
    }
    int64_t sum = 0;
    for (int a = x; a < x1; ++a)
      for (int b = y; b < y1; ++b)
        for (int c = z; c < z1; ++c) {
          used[li(a, b, c)] = 1;
          sum += cell_[st(a, b, c)].value;
        }
    const int64_t cnt = int64_t(x1 - x) * (y1 - y) * (z1 - z);
    const int32_t mean = static_cast<int32_t>(std::llround(static_cast<double>(sum) / static_cast<double>(cnt)));
    out.push_back({{x, y, z}, {x1, y1, z1}, tol == 0 ? v0 : mean});
  };
  if (only_changed) {
    for (uint32_t l : seeds) {
      const int z = static_cast<int>(l % n[2]), y = static_cast<int>((l / n[2]) % n[1]),
                x = static_cast<int>(l / (size_t(n[1]) * n[2]));
      grow(x, y, z);
    }
  } else {
    for (int x = 0; x < n[0]; ++x)
      for (int y = 0; y < n[1]; ++y)
        for (int z = 0; z < n[2]; ++z) grow(x, y, z);
  }
  return out;
}

}  // namespace helimap::core

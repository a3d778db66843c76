#include "helimap/core/shared_map.hpp"

#include <algorithm>
#include <cstdlib>
#include <limits>

namespace helimap::core {

namespace {
// a - b without int32 overflow (clamped): values near the int32 limits from a
// hostile or corrupt delta must not wrap the shared sum
int32_t saturatedDifference(int32_t a, int32_t b) {
  const int64_t d = int64_t(a) - int64_t(b);
  return static_cast<int32_t>(
      std::clamp<int64_t>(d, std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::max()));
}
}  // namespace

SharedMap::SharedMap(const KdTreeOptions& shared_options, const KdTreeOptions& vehicle_options)
    : vehicle_opt_(vehicle_options), shared_([&] {
        KdTreeOptions o = shared_options;
        o.add_mode = AddMode::kAdd;
        return o;
      }()) {
  vehicle_opt_.add_mode = AddMode::kSet;
  vehicle_opt_.merge_tolerance = 0;  // a mirror is exact
}

void SharedMap::setRule(MergeRule rule, int32_t forget_threshold) {
  rule_ = rule;
  forget_threshold_ = std::max<int32_t>(1, forget_threshold);
  if (rule_ == MergeRule::kSum && !bases_.empty()) {
    // back to the plain sum: the forgotten evidence returns to it
    for (const auto& [v, base] : bases_)
      base.forEachLeaf([&](const Leaf& l) {
        if (l.value != 0) shared_.addBox(l.box, l.value);
      });
    bases_.clear();
  }
}

bool SharedMap::confident(int32_t v) const {
  return v != std::numeric_limits<int32_t>::min() && std::abs(v) >= forget_threshold_;
}

uint64_t SharedMap::vehicleVersion(uint32_t v) const {
  auto it = contrib_.find(v);
  return it == contrib_.end() ? 0 : it->second.version;
}

DeltaResult SharedMap::apply(uint32_t vehicle, uint64_t base_version, uint64_t version,
                             std::span<const DeltaLeaf> leaves) {
  for (const auto& l : leaves)
    if (!l.box.valid()) return DeltaResult::kInvalid;
  auto& c = contrib_[vehicle];
  if (version <= c.version) return DeltaResult::kDuplicate;
  if (base_version != 0 && base_version > c.version) return DeltaResult::kGap;
  auto it = mirrors_.find(vehicle);
  if (it == mirrors_.end()) it = mirrors_.emplace(vehicle, KdTree(vehicle_opt_)).first;
  KdTree& mirror = it->second;
  const int32_t init = vehicle_opt_.init_value;
  for (const auto& l : leaves) {
    // the mirror grows over the whole leaf first (new parts hold the init value), so a leaf
    // straddling its root is counted whole, not only its inside part
    mirror.reserve(l.box);
    // add (new - old) over each piece of the mirror the leaf covers
    std::vector<Leaf> pieces;
    mirror.leavesInBox(l.box, [&](const Leaf& m) {
      const Box i{l.box.lo.cwiseMax(m.box.lo), l.box.hi.cwiseMin(m.box.hi)};
      if (i.valid()) pieces.push_back({i, m.value});
    });
    double covered = 0;
    for (const auto& p : pieces) {
      covered += p.box.volume();
      if (p.value != l.value) shared_.addBox(p.box, saturatedDifference(l.value, p.value));
    }
    const bool outside = covered < l.box.volume() * (1 - 1e-9) && pieces.empty();
    if (outside && l.value != init) {
      // outside the mirror's root so far: the old value was the init value
      // (the shared tree grows along the same fixed lattice)
      shared_.addBox(l.box, saturatedDifference(l.value, init));
    }
    mirror.addBox(l.box, l.value);
    // where the value became confident (from below the threshold or from the other sign): the
    // others' contrary evidence is forgotten; a confident value moving within its sign forgets nothing
    if (rule_ == MergeRule::kForgetContradicted && confident(l.value)) {
      if (outside) {
        if (!confident(init) || (init > 0) != (l.value > 0)) forgetContradicted(vehicle, l.box, l.value);
      } else {
        for (const auto& p : pieces)
          if (p.value != l.value && (!confident(p.value) || (p.value > 0) != (l.value > 0)))
            forgetContradicted(vehicle, p.box, l.value);
      }
    }
  }
  mirror.conglomerate();
  c.version = version;
  ++c.deltas;
  c.leaves += leaves.size();
  return DeltaResult::kApplied;
}

void SharedMap::forgetContradicted(uint32_t vehicle, const Box& box, int32_t value) {
  for (auto& [u, mirror] : mirrors_) {
    if (u == vehicle) continue;
    // the pieces of u's mirror, refined by u's baseline, whose contribution has the opposite sign
    struct Piece {
      Box box;
      int32_t mirror, base;
    };
    std::vector<Piece> contrary;
    auto base_it = bases_.find(u);
    mirror.leavesInBox(box, [&](const Leaf& m) {
      const Box i{box.lo.cwiseMax(m.box.lo), box.hi.cwiseMin(m.box.hi)};
      if (!i.valid() || m.value == 0) return;
      auto consider = [&](const Box& b, int32_t base) {
        const int64_t c = int64_t(m.value) - base;
        if ((c > 0 && value < 0) || (c < 0 && value > 0)) contrary.push_back({b, m.value, base});
      };
      if (base_it == bases_.end()) {
        consider(i, 0);
        return;
      }
      bool any = false;
      base_it->second.leavesInBox(i, [&](const Leaf& b) {
        const Box j{i.lo.cwiseMax(b.box.lo), i.hi.cwiseMin(b.box.hi)};
        if (!j.valid()) return;
        any = true;
        consider(j, b.value);
      });
      if (!any) consider(i, 0);  // outside the baseline's root: baseline 0
    });
    if (contrary.empty()) continue;
    if (base_it == bases_.end()) base_it = bases_.emplace(u, KdTree(vehicle_opt_)).first;
    for (const auto& p : contrary) {
      shared_.addBox(p.box, p.base - p.mirror);  // its contribution (mirror - base) leaves the sum
      base_it->second.addBox(p.box, p.mirror);   // and counts from here on
      forgotten_m3_ += p.box.volume();
    }
    base_it->second.conglomerate();
  }
}

KdTree SharedMap::expected() const {
  KdTreeOptions o = shared_.options();
  o.add_mode = AddMode::kAdd;
  KdTree out(o);
  for (const auto& [v, t] : mirrors_) {
    t.forEachLeaf([&](const Leaf& l) {
      if (l.value != 0) out.addBox(l.box, l.value);
    });
    if (auto b = bases_.find(v); b != bases_.end())
      b->second.forEachLeaf([&](const Leaf& l) {
        if (l.value != 0) out.addBox(l.box, -l.value);
      });
  }
  out.conglomerate();
  return out;
}

void SharedMap::restore(uint32_t vehicle, KdTree mirror, uint64_t version, const Contribution& c,
                        std::optional<KdTree> baseline) {
  mirrors_.erase(vehicle);
  mirrors_.emplace(vehicle, std::move(mirror));
  bases_.erase(vehicle);
  if (baseline) bases_.emplace(vehicle, std::move(*baseline));
  contrib_[vehicle] = c;
  contrib_[vehicle].version = version;
}

size_t SharedMap::memoryBytes() const {
  size_t b = shared_.memoryBytes();
  for (const auto& [v, t] : mirrors_) b += t.memoryBytes();
  for (const auto& [v, t] : bases_) b += t.memoryBytes();
  return b;
}

KdTree mergeOf(const std::vector<const KdTree*>& trees, const KdTreeOptions& options) {
  KdTreeOptions o = options;
  o.add_mode = AddMode::kAdd;
  KdTree out(o);
  for (const KdTree* t : trees)
    t->forEachLeaf([&](const Leaf& l) {
      if (l.value != 0) out.addBox(l.box, l.value);
    });
  out.conglomerate();
  return out;
}

}  // namespace helimap::core

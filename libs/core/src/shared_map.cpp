#include "helimap/core/shared_map.hpp"

namespace helimap::core {

SharedMap::SharedMap(const KdTreeOptions& shared_options, const KdTreeOptions& vehicle_options)
    : vehicle_opt_(vehicle_options), shared_([&] {
        KdTreeOptions o = shared_options;
        o.add_mode = AddMode::kAdd;
        return o;
      }()) {
  vehicle_opt_.add_mode = AddMode::kSet;
  vehicle_opt_.merge_tolerance = 0;  // a mirror is exact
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
    // add (new - old) over each piece of the mirror the leaf covers
    std::vector<Leaf> pieces;
    mirror.leavesInBox(l.box, [&](const Leaf& m) {
      const Box i{l.box.lo.cwiseMax(m.box.lo), l.box.hi.cwiseMin(m.box.hi)};
      if (i.valid()) pieces.push_back({i, m.value});
    });
    double covered = 0;
    for (const auto& p : pieces) {
      covered += p.box.volume();
      if (p.value != l.value) shared_.addBox(p.box, l.value - p.value);
    }
    if (covered < l.box.volume() * (1 - 1e-9) && l.value != init) {
      // outside the mirror's root so far: the old value was the init value
      // (the shared tree grows along the same fixed lattice)
      if (pieces.empty()) shared_.addBox(l.box, l.value - init);
    }
    mirror.addBox(l.box, l.value);
  }
  mirror.conglomerate();
  c.version = version;
  ++c.deltas;
  c.leaves += leaves.size();
  return DeltaResult::kApplied;
}

void SharedMap::restore(uint32_t vehicle, KdTree mirror, uint64_t version, const Contribution& c) {
  mirrors_.erase(vehicle);
  mirrors_.emplace(vehicle, std::move(mirror));
  contrib_[vehicle] = c;
  contrib_[vehicle].version = version;
}

size_t SharedMap::memoryBytes() const {
  size_t b = shared_.memoryBytes();
  for (const auto& [v, t] : mirrors_) b += t.memoryBytes();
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

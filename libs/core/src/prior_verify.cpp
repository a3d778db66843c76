#include "helimap/core/prior_verify.hpp"

namespace helimap::core {

void PriorVerifier::check(const LocalMap& map, std::vector<ChangeEvent>& out) {
  const Idx3 o = map.originIndex();
  map.forEachChanged([&](const Idx3& g) {
    const int32_t own = map.at(g), prior = map.prior(g);
    ChangeKind k;
    if (own >= opt_.new_threshold && prior <= 0)
      k = ChangeKind::kNew;
    else if (own <= opt_.vanished_threshold && prior > 0)
      k = ChangeKind::kVanished;
    else if (own >= opt_.new_threshold && prior > 0)
      k = ChangeKind::kConfirmed;
    else
      return;
    // world lattice key: 21 bits per axis, offset so negative indices fit
    auto key = [](int v) { return static_cast<uint64_t>(static_cast<int64_t>(v) + (1 << 20)) & 0x1fffff; };
    const uint64_t id = (key(o[0] + g[0]) << 42) | (key(o[1] + g[1]) << 21) | key(o[2] + g[2]);
    auto it = reported_.find(id);
    if (it != reported_.end() && it->second == k) return;
    reported_[id] = k;
    if (k == ChangeKind::kConfirmed) {
      ++confirmed_;
      return;  // agreement is counted, not published cell by cell
    }
    out.push_back({k, map.cellBox(g), prior, own});
  });
}

}  // namespace helimap::core

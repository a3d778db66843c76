#include "helimap/core/link_budget.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace helimap::core {

namespace {
// a box touching more regions than this is marked only in its first ones
// (a root-sized leaf of a fresh tree; markAll walks the leaves instead)
constexpr int64_t kMaxRegionsPerBox = 1 << 20;
}  // namespace

void LinkBudgetOptions::validate() const {
  auto bad = [](const char* f, const std::string& why) {
    throw std::invalid_argument(std::string("link.") + f + ": " + why);
  };
  if (!(budget_bytes_per_s >= 0) || budget_bytes_per_s > 1e10) bad("budget_bytes_per_s", "expected 0 .. 1e10");
  if (!(burst_s > 0) || burst_s > 600) bad("burst_s", "expected (0, 600]");
  if (!(region_m > 0) || region_m > 1000) bad("region_m", "expected (0, 1000]");
  if (!(near_vehicle_m >= 0)) bad("near_vehicle_m", "expected >= 0");
  if (!(reserved_bytes_per_s >= 0) || (budget_bytes_per_s > 0 && reserved_bytes_per_s >= 0.9 * budget_bytes_per_s))
    bad("reserved_bytes_per_s", "expected >= 0 and below 90 % of budget_bytes_per_s");
}

TokenBucket::TokenBucket(double bytes_per_s, double burst_s)
    : rate_(bytes_per_s), cap_(bytes_per_s * burst_s), tokens_(bytes_per_s * burst_s) {}

void TokenBucket::refill(int64_t now_ns) {
  if (last_ns_ >= 0 && now_ns > last_ns_) tokens_ = std::min(cap_, tokens_ + rate_ * (now_ns - last_ns_) * 1e-9);
  last_ns_ = now_ns;
}

LinkPlanner::LinkPlanner(const LinkBudgetOptions& o) : opt_(o) {
  opt_.validate();
}

Box LinkPlanner::boxOf(const Key& k) const {
  const double r = opt_.region_m;
  return {Vec3(k[0] * r, k[1] * r, k[2] * r), Vec3((k[0] + 1) * r, (k[1] + 1) * r, (k[2] + 1) * r)};
}

void LinkPlanner::mark(const Box& b, uint64_t seq) {
  if (!b.lo.allFinite() || !b.hi.allFinite() || !b.valid()) return;
  const double r = opt_.region_m;
  Key lo, hi;
  int64_t n = 1;
  for (int i = 0; i < 3; ++i) {
    lo[i] = static_cast<int32_t>(std::floor(b.lo[i] / r));
    hi[i] = static_cast<int32_t>(std::floor(std::nextafter(b.hi[i], b.lo[i]) / r));
    n *= int64_t(hi[i]) - lo[i] + 1;
  }
  int64_t done = 0;
  for (int32_t x = lo[0]; x <= hi[0]; ++x)
    for (int32_t y = lo[1]; y <= hi[1]; ++y)
      for (int32_t z = lo[2]; z <= hi[2]; ++z) {
        if (++done > kMaxRegionsPerBox) return;
        auto [it, fresh] = dirty_.try_emplace(Key{x, y, z}, Region{seq, false});
        if (fresh) ++stats_.regions_marked;
        it->second.coarse_done = false;  // changed again: judge it anew
      }
  (void)n;
}

void LinkPlanner::markAll(const KdTree& tree, uint64_t seq, bool everything) {
  tree.forEachLeaf([&](const Leaf& l) {
    if (everything || l.value != tree.options().init_value) mark(l.box, seq);
  });
  if (everything) {
    for (const auto& [k, r] : dirty_) known_.insert(k);
    for (const auto& [k, r] : inflight_) known_.insert(k);
  }
}

LinkPiece LinkPlanner::take(const KdTree& tree, const Vec3& vehicle, size_t max_leaves) {
  LinkPiece piece;
  if (dirty_.empty()) return piece;
  // classify every dirty region (cheap: one stats query each)
  struct Cand {
    int cls;
    uint64_t since;
    Key key;
    bool occupied;
  };
  std::vector<Cand> cands;
  cands.reserve(dirty_.size());
  const double reach = opt_.near_vehicle_m + opt_.region_m * std::sqrt(3.0) / 2;
  const int32_t init = tree.options().init_value;
  for (auto it = dirty_.begin(); it != dirty_.end();) {
    const Key k = it->first;
    const Box rb = boxOf(k);
    const auto st = tree.statsInBox(rb);
    const bool occ = st && st->max > 0;
    const bool unknown_only = !st || (st->min == init && st->max == init);
    if (unknown_only && !known_.count(k)) {
      ++stats_.unknown_dropped;  // the site holds the init value there already
      it = dirty_.erase(it);
      continue;
    }
    int cls;
    if (occ)
      cls = (rb.center() - vehicle).norm() <= reach ? 0 : 1;
    else if (!unknown_only)
      cls = it->second.coarse_done ? 3 : 2;
    else
      cls = 4;
    cands.push_back({cls, it->second.since, k, occ});
    ++it;
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) {
    return a.cls != b.cls ? a.cls < b.cls : (a.since != b.since ? a.since < b.since : a.key < b.key);
  });
  for (const auto& c : cands) {
    const Box rb = boxOf(c.key);
    std::vector<DeltaLeaf> region;
    bool coarse = false;
    // boxes travel as float32: one that is empty there would be refused by the site
    auto travels = [](const Box& b) {
      for (int a = 0; a < 3; ++a)
        if (!(static_cast<float>(b.lo[a]) < static_cast<float>(b.hi[a]))) return false;
      return true;
    };
    if (c.cls == 2) {
      // the coarse view: the region (within the tree) as one box with the volume-weighted mean of its leaves
      const Box rr{rb.lo.cwiseMax(tree.rootBox().lo), rb.hi.cwiseMin(tree.rootBox().hi)};
      const auto st = rr.valid() ? tree.statsInBox(rr) : std::nullopt;
      if (st && st->covered_volume > 0 && std::lround(st->mean) != 0 && travels(rr)) {
        region.push_back({rr, static_cast<int32_t>(std::lround(st->mean))});
        coarse = true;
      }
    }
    if (!coarse)
      tree.leavesInBox(rb, [&](const Leaf& l) {
        const Box i{l.box.lo.cwiseMax(rb.lo), l.box.hi.cwiseMin(rb.hi)};
        if (i.valid() && travels(i)) region.push_back({i, l.value});
      });
    if (!piece.leaves.empty() && piece.leaves.size() + region.size() > max_leaves) break;
    bool known_value = false;
    for (const auto& l : region) known_value = known_value || l.value != init;
    if (known_value) known_.insert(c.key);
    piece.leaves.insert(piece.leaves.end(), region.begin(), region.end());
    ++piece.regions;
    piece.best_priority = std::min(piece.best_priority, c.cls);
    auto it = dirty_.find(c.key);
    Region r = it->second;
    dirty_.erase(it);
    inflight_[c.key] = r;
    if (coarse) {
      inflight_coarse_.insert(c.key);
      ++piece.coarse_regions;
    }
    if (piece.leaves.size() >= max_leaves) break;
  }
  ++stats_.pieces;
  stats_.leaves += piece.leaves.size();
  return piece;
}

void LinkPlanner::commit() {
  for (const auto& [k, r] : inflight_) {
    if (inflight_coarse_.count(k)) {
      ++stats_.coarse_sent;
      // refine later, unless it changed meanwhile (then it is dirty already, to be judged anew)
      dirty_.try_emplace(k, Region{r.since, true});
    } else {
      ++stats_.refined;
    }
  }
  inflight_.clear();
  inflight_coarse_.clear();
}

void LinkPlanner::restore() {
  for (const auto& [k, r] : inflight_) {
    auto [it, fresh] = dirty_.try_emplace(k, r);
    if (!fresh) it->second.since = std::min(it->second.since, r.since);
    ++stats_.restored;
  }
  inflight_.clear();
  inflight_coarse_.clear();
}

}  // namespace helimap::core

// The shared map of several vehicles (thesis §9.1.2), the merge rule, and the
// idempotent application of per-vehicle deltas.
//
// Each vehicle's global map arrives as deltas: its changed leaves with their
// new values (Set semantics). The merger keeps a mirror tree per vehicle and a
// shared tree whose value at every point is the SUM over vehicles of their
// values there (log-odds of independent evidence add; the thesis' integer
// occupancies add as well). Applying a leaf therefore adds (new - old) for
// each piece of the vehicle's mirror that it covers, then sets the mirror.
// mergeOf(trees) computes the same from whole maps, for checking.
//
// MergeRule::kForgetContradicted (the merger's default) adds one thing: when
// a vehicle's value in a region becomes confident (reaches forget_threshold
// in magnitude from below it or from the other sign), the evidence of the other vehicles there of the opposite
// sign is taken out of the sum (each vehicle's contribution is its mirror
// minus a baseline, and the baseline is set to the mirror there). What those
// vehicles observe there afterwards counts again (their changes from the
// baseline). So an obstacle that left is cleared from the shared map by any
// vehicle that sees through its place, and a new one appears at once where
// others saw free space; where the vehicles agree, their evidence adds as
// before. The shared value is then sum over vehicles of (mirror - baseline),
// which expected() recomputes from scratch.
//
// A delta is applied at most once: by (vehicle, version). Versions are
// (incarnation << 32 | tree version); base_version 0 means "full": the leaves
// cover the vehicle's whole map.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <cstdint>
#include <map>
#include <optional>
#include <span>
#include <vector>

namespace helimap::core {

struct DeltaLeaf {
  Box box;
  int32_t value;
};

enum class DeltaResult { kApplied, kDuplicate, kGap, kInvalid };

enum class MergeRule { kSum, kForgetContradicted };

class SharedMap {
 public:
  explicit SharedMap(const KdTreeOptions& shared_options, const KdTreeOptions& vehicle_options);
  // forget_threshold: the magnitude of a changed value that contradicts others (> 0).
  void setRule(MergeRule rule, int32_t forget_threshold);
  [[nodiscard]] MergeRule rule() const { return rule_; }

  DeltaResult apply(uint32_t vehicle, uint64_t base_version, uint64_t version, std::span<const DeltaLeaf> leaves);
  size_t conglomerate() { return shared_.conglomerate(); }

  [[nodiscard]] const KdTree& shared() const { return shared_; }
  KdTree& sharedMutable() { return shared_; }
  [[nodiscard]] uint64_t vehicleVersion(uint32_t v) const;
  struct Contribution {
    uint64_t deltas = 0, leaves = 0, version = 0;
  };
  [[nodiscard]] const std::map<uint32_t, Contribution>& contributions() const { return contrib_; }
  [[nodiscard]] const std::map<uint32_t, KdTree>& mirrors() const { return mirrors_; }
  // Per vehicle with forgotten evidence: the baseline its contribution is counted from.
  [[nodiscard]] const std::map<uint32_t, KdTree>& baselines() const { return bases_; }
  // For reload: restore a vehicle's mirror, baseline (empty: none) and version.
  void restore(uint32_t vehicle, KdTree mirror, uint64_t version, const Contribution& c,
               std::optional<KdTree> baseline = std::nullopt);
  [[nodiscard]] size_t memoryBytes() const;
  // Sum over vehicles of (mirror - baseline), from scratch (for checking).
  [[nodiscard]] KdTree expected() const;
  // Cells (volume, m^3) whose evidence was taken out of the sum so far.
  [[nodiscard]] double forgottenVolume() const { return forgotten_m3_; }

 private:
  void forgetContradicted(uint32_t vehicle, const Box& box, int32_t value);
  [[nodiscard]] bool confident(int32_t v) const;
  KdTreeOptions vehicle_opt_;
  KdTree shared_;
  MergeRule rule_ = MergeRule::kSum;
  int32_t forget_threshold_ = 810;
  double forgotten_m3_ = 0;
  std::map<uint32_t, KdTree> mirrors_;
  std::map<uint32_t, KdTree> bases_;
  std::map<uint32_t, Contribution> contrib_;
};

// The merge of whole per-vehicle maps by the same rule (sum of values).
KdTree mergeOf(const std::vector<const KdTree*>& trees, const KdTreeOptions& options);

}  // namespace helimap::core

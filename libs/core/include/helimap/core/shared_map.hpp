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
// A delta is applied at most once: by (vehicle, version). Versions are
// (incarnation << 32 | tree version); base_version 0 means "full": the leaves
// cover the vehicle's whole map.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <cstdint>
#include <map>
#include <span>
#include <vector>

namespace helimap::core {

struct DeltaLeaf {
  Box box;
  int32_t value;
};

enum class DeltaResult { kApplied, kDuplicate, kGap, kInvalid };

class SharedMap {
 public:
  explicit SharedMap(const KdTreeOptions& shared_options, const KdTreeOptions& vehicle_options);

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
  // For reload: restore a vehicle's mirror and version.
  void restore(uint32_t vehicle, KdTree mirror, uint64_t version, const Contribution& c);
  [[nodiscard]] size_t memoryBytes() const;

 private:
  KdTreeOptions vehicle_opt_;
  KdTree shared_;
  std::map<uint32_t, KdTree> mirrors_;
  std::map<uint32_t, Contribution> contrib_;
};

// The merge of whole per-vehicle maps by the same rule (sum of values).
KdTree mergeOf(const std::vector<const KdTree*>& trees, const KdTreeOptions& options);

}  // namespace helimap::core

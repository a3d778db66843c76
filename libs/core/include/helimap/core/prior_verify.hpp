// Target verification against the prior (thesis §3.3): the vehicle's own
// evidence in its window against what its prior layer said (the shared map
// read back, or an a-priori map). Pure.
//   NEW       own evidence says occupied (>= new_threshold) where the prior was
//             free or unknown: an obstacle the prior did not have;
//   VANISHED  own evidence says free (<= vanished_threshold: the cell was seen
//             through repeatedly) where the prior said occupied: the fused
//             view clears it (own evidence decides once observed);
//   CONFIRMED own evidence occupied where the prior was occupied.
// Each cell (by its world lattice index) is reported once per kind until it
// changes class again.
#pragma once

#include "helimap/core/local_map.hpp"

#include <cstdint>
#include <unordered_map>
#include <vector>

namespace helimap::core {

enum class ChangeKind : uint8_t { kNew = 0, kVanished = 1, kConfirmed = 2 };

struct ChangeEvent {
  ChangeKind kind;
  Box cell;
  int32_t prior;
  int32_t own;
};

struct VerifyOptions {
  int32_t new_threshold = 1200;       // about two hits net (clamped rule: +847 a hit, -405 a miss)
  int32_t vanished_threshold = -800;  // about two misses net
};

class PriorVerifier {
 public:
  explicit PriorVerifier(const VerifyOptions& o = {}) : opt_(o) {}
  // Checks the cells changed since the map's last clearChanged(); appends the events.
  void check(const LocalMap& map, std::vector<ChangeEvent>& out);
  [[nodiscard]] uint64_t confirmed() const { return confirmed_; }

 private:
  VerifyOptions opt_;
  std::unordered_map<uint64_t, ChangeKind> reported_;  // world lattice key -> last kind reported
  uint64_t confirmed_ = 0;
};

}  // namespace helimap::core

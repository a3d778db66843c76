// An exact replica of a map kept from one snapshot plus the versioned delta
// stream (the live map: docs/live-map.md). Pure; the DDS side is
// libs/live/replica_client.
//
// Versions are (epoch << 32 | tree version) as SharedMapDelta carries them.
// A replica at version R applies a delta (base B -> version V) when it is of
// the same epoch and B <= R < V: the delta holds every leaf changed after B,
// each with its value at V, so applying it (Set semantics) brings any state
// between B and V to V. V <= R is stale (ignored); B > R, or another epoch, is
// a gap: the replica needs a snapshot. Deltas that arrive while it waits for
// one are kept (bounded) and applied on top of the snapshot.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/shared_map.hpp"

#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <vector>

namespace helimap::core {

enum class ReplicaResult : uint8_t { kApplied, kStale, kGap, kBuffered };

struct ReplicaStats {
  uint64_t snapshots = 0, applied = 0, stale = 0, gaps = 0, leaves = 0, dropped_buffered = 0;
};

class MapReplica {
 public:
  explicit MapReplica(size_t max_buffered = 64) : max_buffered_(max_buffered) {}

  [[nodiscard]] bool ready() const { return tree_.has_value(); }
  [[nodiscard]] uint64_t version() const { return version_; }
  [[nodiscard]] const KdTree& tree() const { return *tree_; }
  [[nodiscard]] const ReplicaStats& stats() const { return stats_; }

  // Replaces the replica by a snapshot of `version`, then applies the kept
  // deltas that follow it. Returns the result of the last one applied (kApplied
  // when none was kept, kGap when the kept ones do not join the snapshot).
  ReplicaResult loadSnapshot(KdTree tree, uint64_t version);
  ReplicaResult apply(uint64_t base_version, uint64_t version, std::span<const DeltaLeaf> leaves);
  // Forget the replica (e.g. before asking for a new snapshot); keeps buffering.
  void invalidate();

 private:
  ReplicaResult applyNow(uint64_t base, uint64_t version, std::span<const DeltaLeaf> leaves);
  struct Kept {
    uint64_t base, version;
    std::vector<DeltaLeaf> leaves;
  };
  size_t max_buffered_;
  std::optional<KdTree> tree_;
  uint64_t version_ = 0;
  std::deque<Kept> kept_;
  ReplicaStats stats_;
};

// Cuts an encoding into chunks of at most max_bytes.
std::vector<std::span<const uint8_t>> chunkBytes(std::span<const uint8_t> bytes, size_t max_bytes);

// Reassembles a chunked snapshot; rejects chunks that do not belong.
class SnapshotAssembler {
 public:
  // A new transfer (forgets an unfinished one).
  void start(uint64_t request_id, uint32_t chunk_count, uint64_t total_bytes, uint32_t crc32, uint64_t version);
  // false: the chunk is not of this transfer or inconsistent (ignored).
  bool add(uint64_t request_id, uint32_t index, uint32_t chunk_count, uint64_t total_bytes, uint32_t crc32,
           uint64_t version, std::span<const uint8_t> data);
  [[nodiscard]] bool complete() const { return active_ && received_ == count_; }
  // The whole encoding once complete and its CRC matches; nullopt otherwise.
  [[nodiscard]] std::optional<std::vector<uint8_t>> take();
  [[nodiscard]] uint64_t version() const { return version_; }
  [[nodiscard]] bool active() const { return active_; }

 private:
  bool active_ = false;
  uint64_t request_ = 0, total_ = 0, version_ = 0;
  uint32_t count_ = 0, crc_ = 0, received_ = 0;
  std::vector<std::vector<uint8_t>> parts_;
};

}  // namespace helimap::core

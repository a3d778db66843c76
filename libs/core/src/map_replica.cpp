#include "helimap/core/map_replica.hpp"

#include "helimap/core/map_codec.hpp"

namespace helimap::core {

namespace {
uint32_t epochOf(uint64_t v) {
  return static_cast<uint32_t>(v >> 32);
}
}  // namespace

void MapReplica::invalidate() {
  tree_.reset();
  version_ = 0;
}

ReplicaResult MapReplica::applyNow(uint64_t base, uint64_t version, std::span<const DeltaLeaf> leaves) {
  if (version <= version_ && epochOf(version) == epochOf(version_)) {
    ++stats_.stale;
    return ReplicaResult::kStale;
  }
  if (base == 0 || epochOf(base) != epochOf(version_) || base > version_ || epochOf(version) != epochOf(version_)) {
    ++stats_.gaps;
    return ReplicaResult::kGap;
  }
  for (const auto& l : leaves) tree_->addBox(l.box, l.value, AddMode::kSet);
  version_ = version;
  ++stats_.applied;
  stats_.leaves += leaves.size();
  return ReplicaResult::kApplied;
}

ReplicaResult MapReplica::apply(uint64_t base, uint64_t version, std::span<const DeltaLeaf> leaves) {
  if (!tree_) {
    kept_.push_back({base, version, {leaves.begin(), leaves.end()}});
    while (kept_.size() > max_buffered_) {
      kept_.pop_front();
      ++stats_.dropped_buffered;
    }
    return ReplicaResult::kBuffered;
  }
  return applyNow(base, version, leaves);
}

ReplicaResult MapReplica::loadSnapshot(KdTree tree, uint64_t version) {
  tree_ = std::move(tree);
  version_ = version;
  ++stats_.snapshots;
  ReplicaResult last = ReplicaResult::kApplied;
  while (!kept_.empty()) {
    Kept k = std::move(kept_.front());
    kept_.pop_front();
    const auto r = applyNow(k.base, k.version, k.leaves);
    if (r == ReplicaResult::kStale) continue;  // already in the snapshot
    last = r;
    if (r == ReplicaResult::kGap) {
      kept_.clear();
      break;
    }
  }
  return last;
}

std::vector<std::span<const uint8_t>> chunkBytes(std::span<const uint8_t> bytes, size_t max_bytes) {
  std::vector<std::span<const uint8_t>> out;
  if (max_bytes == 0) max_bytes = 1;
  for (size_t at = 0; at < bytes.size(); at += max_bytes)
    out.push_back(bytes.subspan(at, std::min(max_bytes, bytes.size() - at)));
  if (out.empty()) out.push_back(bytes);
  return out;
}

void SnapshotAssembler::start(uint64_t request_id, uint32_t chunk_count, uint64_t total_bytes, uint32_t crc32,
                              uint64_t version) {
  active_ = true;
  request_ = request_id;
  count_ = chunk_count;
  total_ = total_bytes;
  crc_ = crc32;
  version_ = version;
  received_ = 0;
  parts_.assign(chunk_count, {});
}

bool SnapshotAssembler::add(uint64_t request_id, uint32_t index, uint32_t chunk_count, uint64_t total_bytes,
                            uint32_t crc32, uint64_t version, std::span<const uint8_t> data) {
  if (!active_ || request_id != request_ || chunk_count != count_ || total_bytes != total_ || crc32 != crc_ ||
      version != version_ || index >= count_)
    return false;
  if (!parts_[index].empty() || (data.empty() && total_ > 0)) return false;
  parts_[index].assign(data.begin(), data.end());
  ++received_;
  return true;
}

std::optional<std::vector<uint8_t>> SnapshotAssembler::take() {
  if (!complete()) return std::nullopt;
  std::vector<uint8_t> all;
  all.reserve(total_);
  for (auto& p : parts_) all.insert(all.end(), p.begin(), p.end());
  active_ = false;
  parts_.clear();
  if (all.size() != total_ || crc32(all) != crc_) return std::nullopt;
  return all;
}

}  // namespace helimap::core

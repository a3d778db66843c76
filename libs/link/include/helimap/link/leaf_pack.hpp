// The packed form of a delta's leaves on the vehicle -> site link
// (MapDelta.leaf_encoding = 1, docs/protocols.md): each leaf as the 28-byte
// MapBox record (lo[3], hi[3] float32, value int32, little-endian), the
// records byte-shuffled (byte 0 of every record, then byte 1, ...: the slowly
// varying bytes of neighbouring floats end up side by side) and compressed as
// one zstd frame.
#pragma once

#include "helimap/core/shared_map.hpp"

#include <cstdint>
#include <span>
#include <stdexcept>
#include <vector>

namespace helimap::link {

inline constexpr size_t kRecordBytes = 28;
inline constexpr size_t kMaxPackedLeaves = size_t(4) << 20;  // a piece never holds more

struct PackError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::vector<uint8_t> packLeaves(std::span<const core::DeltaLeaf> leaves, int level = 3);
// Throws PackError naming the fault (not zstd, a size that is not count x 28,
// more than kMaxPackedLeaves, a frame that does not decompress).
std::vector<core::DeltaLeaf> unpackLeaves(std::span<const uint8_t> packed, uint32_t count);

}  // namespace helimap::link

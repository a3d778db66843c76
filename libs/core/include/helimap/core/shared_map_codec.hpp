// Byte encoding of the merger's durable state (the shared map file,
// docs/formats.md): the shared tree, each vehicle's mirror with its version
// and counts, and the arbiter's next fencing token.
//
// Layout (little endian): magic "HELIMAPS" | u32 format version (1) |
// u64 next token | u64 length + shared tree (map codec) | u32 vehicle count |
// per vehicle: u32 id, u64 version, u64 deltas, u64 leaves, u64 length +
// mirror tree (map codec) | u32 CRC-32 of everything before it.
#pragma once

#include "helimap/core/shared_map.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace helimap::core {

std::vector<uint8_t> encodeShared(const SharedMap& m, uint64_t next_token);
struct DecodedShared {
  SharedMap map;
  uint64_t next_token;
};
// Throws MapFormatError naming what is wrong.
DecodedShared decodeShared(std::span<const uint8_t> bytes, const KdTreeOptions& opt);

}  // namespace helimap::core

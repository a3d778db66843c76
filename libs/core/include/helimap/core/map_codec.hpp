// Byte encoding of a kd-tree (the saved map file, docs/formats.md).
//
// Layout (little endian):
//   magic "HELIMAPK" | u32 format version (1) | u32 header bytes | header |
//   u64 node count | nodes (u8 axis, i32 value) * count | u32 CRC-32 (IEEE) of
//   everything before it.
// header: root box (6 f64), initial box (6 f64), min cell f64, merge tol i32,
// init value i32, add mode u8, parent value u8, split policy u8, flat z f64,
// grow u8, grow steps u32, tree version u32, then the metadata string
// (u32 length + bytes; free-form key=value lines, e.g. vehicle id, seq).
//
// decode() never half-loads: it validates the magic, version, sizes (against
// the buffer length, so a hostile count cannot make it allocate without
// bound), the CRC and the tree structure before returning.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace helimap::core {

class MapFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// 2: the header's option flags may hold the thesis' tree modes (4, 8, 16); written only for
// such a tree, so that a build that knows only version 1 refuses it instead of reading it as a
// default-mode tree. Other maps are still written as version 1.
inline constexpr uint32_t kMapFormatVersion = 2;

uint32_t crc32(std::span<const uint8_t> data, uint32_t crc = 0);

std::vector<uint8_t> encodeMap(const KdTree& tree, const std::string& metadata = {});

struct DecodedMap {
  KdTree tree;
  std::string metadata;
};
// Throws MapFormatError naming what is wrong.
DecodedMap decodeMap(std::span<const uint8_t> bytes);

}  // namespace helimap::core

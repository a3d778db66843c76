// OctoMap binary trees (.bt), read by helimap's own validating parser (no
// liboctomap: a hostile file is never handed to anything else), and imported
// into a kd-tree as an a-priori map. Writing .bt is libs/interchange's.
#pragma once

#include "helimap/core/kd_tree.hpp"

#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace helimap::io {

struct BtLeaf {
  core::Box box;
  bool occupied;
};
struct BtMap {
  double resolution = 0;
  std::vector<BtLeaf> leaves;
};
class BtFormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
// Reads a .bt with our own validating parser (header, resolution, the binary
// tree checked against the file length and OctoMap's depth limit of 16) and
// never hands a hostile file to anything else. Memory is bounded by the file
// size. Throws BtFormatError naming what is wrong.
BtMap readBt(const std::string& path, size_t max_bytes = size_t(1) << 30);
// The same from the file's bytes (`name` in messages).
BtMap parseBt(std::span<const uint8_t> bytes, const std::string& name);
// Adds a .bt as an a-priori map: occupied leaves get occ_value, free leaves free_value.
// A leaf whose faces do not fall on the tree's split planes is cut down to its
// minimum cell along them, so the cost is bounded before anything is added: an
// import that would make more than max_leaves leaves throws BtFormatError.
size_t importBt(const BtMap& bt, core::KdTree& into, int32_t occ_value = 3476, int32_t free_value = -1992,
                size_t max_leaves = size_t(1) << 24);

}  // namespace helimap::io

// A MapDelta's packed leaves (byte-shuffled, zstd): any bytes and count are
// refused with PackError or give exactly `count` leaves; what unpacks packs
// and unpacks back the same.
#include "helimap/link/leaf_pack.hpp"

#include <cstdlib>
#include <cstring>

using namespace helimap;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 4) return 0;
  uint32_t count;
  std::memcpy(&count, data, 4);
  try {
    const auto leaves = link::unpackLeaves(std::span<const uint8_t>(data + 4, size - 4), count);
    if (leaves.size() != count) std::abort();
    const auto again = link::unpackLeaves(link::packLeaves(leaves), count);
    for (size_t i = 0; i < leaves.size(); ++i)
      if (std::memcmp(&again[i].value, &leaves[i].value, 4) != 0) std::abort();
  } catch (const link::PackError&) {
  }
  return 0;
}

// Saved maps (.hmap), the shared map file and local window frames: any bytes
// are refused with MapFormatError or load; what loads saves and loads back
// the same.
#include "helimap/core/map_codec.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/core/window_frame.hpp"

#include <cstdlib>
#include <cstring>

using namespace helimap::core;

namespace {
void decodeAll(std::span<const uint8_t> in);
}

// Each input twice: as it is (the CRC refuses nearly every mutation), and with
// its last four bytes replaced by the CRC-32 of the rest, so that the fuzzer
// reaches the structure behind the checksum.
extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  decodeAll(std::span<const uint8_t>(data, size));
  if (size >= 8) {
    std::vector<uint8_t> fixed(data, data + size);
    const uint32_t crc = crc32(std::span<const uint8_t>(fixed.data(), size - 4));
    std::memcpy(fixed.data() + size - 4, &crc, 4);
    decodeAll(fixed);
  }
  return 0;
}

namespace {
void decodeAll(std::span<const uint8_t> in) {
  try {
    const auto d = decodeMap(in);
    const auto again = decodeMap(encodeMap(d.tree, d.metadata));
    if (!again.tree.sameFunction(d.tree) || again.metadata != d.metadata) std::abort();
  } catch (const MapFormatError&) {
  }
  try {
    const auto s = decodeShared(in, KdTreeOptions{});
    (void)s.map.shared().leafCount();
  } catch (const MapFormatError&) {
  }
  try {
    const auto w = decodeWindowFrame(in);
    (void)encodeWindowFrame(w);
  } catch (const MapFormatError&) {
  }
}
}  // namespace

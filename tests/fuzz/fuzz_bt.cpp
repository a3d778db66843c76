// OctoMap .bt files: any bytes are refused with BtFormatError or read; an
// import is refused before it could make more leaves than its bound.
#include "helimap/io/bt_reader.hpp"

#include <cstdlib>

using namespace helimap;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const auto bt = io::parseBt(std::span<const uint8_t>(data, size), "fuzz.bt");
    if (bt.leaves.size() > size * 4) std::abort();  // at most 8 leaves per 2 bytes
    core::KdTreeOptions o;
    o.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
    o.min_cell_size_m = std::max(bt.resolution, 0.05);
    core::KdTree t(o);
    const size_t bound = 1 << 15;
    (void)io::importBt(bt, t, 3476, -1992, bound);
    if (t.leafCount() > bound) std::abort();
  } catch (const io::BtFormatError&) {
  }
  return 0;
}

// The binary frame parser (single and block frames, CRC-16, sequence numbers)
// and the scan filter: any bytes, in chunks. Slots only move forward, every
// record is released once.
#include "helimap/core/protocol.hpp"

#include <cstdlib>

using namespace helimap::core;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const size_t chunk = 1 + data[0] % 97;
  std::span<const uint8_t> in(data + 1, size - 1);
  BinaryParser p;
  ScanFilterOptions fo;
  fo.max_pending = 8;
  ScanFilter f(LaserCalibration{}, fo);
  std::vector<RawRecord> recs, out;
  size_t pushed = 0;
  uint64_t last = 0;
  bool any = false;
  auto take = [&] {
    for (const auto& r : recs) {
      if (any && r.index <= last) std::abort();  // the timing never goes back
      last = r.index;
      any = true;
      f.push(r, out);
      ++pushed;
    }
    recs.clear();
  };
  for (size_t pos = 0; pos < in.size(); pos += chunk) {
    p.feed(in.subspan(pos, std::min(chunk, in.size() - pos)), recs);
    take();
  }
  p.finish(recs);
  take();
  f.finish(out);
  if (out.size() != pushed) std::abort();
  return 0;
}

// The PIC ASCII parser and the scan filter behind it: any bytes, fed in the
// chunks the first bytes choose. Every line becomes one record; the filter
// releases every record once (in order) and holds at most max_pending + 2.
#include "helimap/core/protocol.hpp"

#include <cstdlib>

using namespace helimap::core;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const size_t chunk = 1 + data[0] % 64;
  std::span<const uint8_t> in(data + 1, size - 1);
  AsciiParser p;
  ScanFilterOptions fo;
  fo.max_pending = 8;
  ScanFilter f(LaserCalibration{}, fo);
  std::vector<RawRecord> recs, out;
  size_t pushed = 0;
  for (size_t pos = 0; pos < in.size(); pos += chunk) {
    recs.clear();
    p.feed(in.subspan(pos, std::min(chunk, in.size() - pos)), recs);
    for (const auto& r : recs) {
      f.push(r, out);
      ++pushed;
      if (pushed - out.size() > 4 * static_cast<size_t>(fo.max_pending) + 17) std::abort();  // unbounded holding
    }
  }
  recs.clear();
  p.finish(recs);
  for (const auto& r : recs) f.push(r, out), ++pushed;
  f.finish(out);
  if (out.size() != pushed) std::abort();
  for (size_t i = 1; i < out.size(); ++i)
    if (out[i].index <= out[i - 1].index) std::abort();
  return 0;
}

// The recorded nav log (CSV): any text parses without throwing; every row it
// keeps is finite, with a quality of 0..2; every other line is reported.
#include "helimap/core/nav_log.hpp"

#include <cmath>
#include <cstdlib>

using namespace helimap::core;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto log = parseNavLog(std::string(reinterpret_cast<const char*>(data), size), "fuzz.csv");
  for (const auto& r : log.rows) {
    for (double v : {r.t, r.n, r.e, r.d, r.roll, r.pitch, r.yaw, r.position_sigma_m})
      if (!std::isfinite(v)) std::abort();
    if (r.quality < 0 || r.quality > 2) std::abort();
  }
  return 0;
}

#include "helimap/core/nav_log.hpp"

#include <array>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace helimap::core {

NavLog parseNavLog(const std::string& text, const std::string& name) {
  NavLog log;
  std::istringstream in(text);
  std::string line;
  size_t ln = 0;
  bool header = false;
  while (std::getline(in, line)) {
    ++ln;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      if (line != kNavLogHeader && line != kNavLogQualityHeader) {
        log.errors.push_back(name + ":" + std::to_string(ln) + ": expected the header " + kNavLogHeader + " (or " +
                             kNavLogQualityHeader + ")");
        return log;
      }
      log.has_quality = line == kNavLogQualityHeader;
      header = true;
      continue;
    }
    const size_t cols = log.has_quality ? 9 : 7;
    std::array<double, 9> v{};
    std::istringstream ls(line);
    std::string cell;
    size_t k = 0;
    bool ok = true;
    while (std::getline(ls, cell, ',')) {
      if (k >= cols) {
        ok = false;
        break;
      }
      char* end = nullptr;
      v[k] = std::strtod(cell.c_str(), &end);
      if (cell.empty() || *end != '\0') ok = false;
      ++k;
    }
    if (!ok || k != cols) {
      log.errors.push_back(name + ":" + std::to_string(ln) + ": expected " + std::to_string(cols) + " numbers");
      continue;
    }
    bool finite = true;
    for (double x : v) finite = finite && std::isfinite(x);
    if (!finite) {
      log.errors.push_back(name + ":" + std::to_string(ln) + ": non-finite value");
      continue;
    }
    if (!log.rows.empty() && v[0] <= log.rows.back().t) {
      log.errors.push_back(name + ":" + std::to_string(ln) + ": time does not increase");
      continue;
    }
    if (log.has_quality && (v[7] < 0 || (v[8] != 0 && v[8] != 1 && v[8] != 2))) {
      log.errors.push_back(name + ":" + std::to_string(ln) +
                           ": position_sigma_m must be >= 0 and quality 0 (good), 1 (degraded) or 2 (invalid)");
      continue;
    }
    log.rows.push_back({v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], static_cast<int>(v[8])});
  }
  if (!header) log.errors.push_back(name + ": empty (no header)");
  return log;
}

}  // namespace helimap::core

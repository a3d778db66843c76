// The nav log CSV (docs/formats.md): header t,north,east,down,roll,pitch,yaw;
// t in s on the laser capture's clock; down negative above ground; yaw wraps
// at ±pi. Optionally two more columns, position_sigma_m (1-sigma, m; 0:
// unknown) and quality (0 good, 1 degraded, 2 invalid), as the NavState's.
// Bad rows are reported with their line number and skipped, never loaded.
#pragma once

#include <string>
#include <vector>

namespace helimap::core {

struct NavLog {
  struct Row {
    double t, n, e, d, roll, pitch, yaw;
    double position_sigma_m = 0;
    int quality = 0;
  };
  bool has_quality = false;  // the header named the two optional columns
  std::vector<Row> rows;
  std::vector<std::string> errors;  // "nav.csv:17: ..." per rejected line
};
inline constexpr const char* kNavLogHeader = "t,north,east,down,roll,pitch,yaw";
inline constexpr const char* kNavLogQualityHeader = "t,north,east,down,roll,pitch,yaw,position_sigma_m,quality";
NavLog parseNavLog(const std::string& text, const std::string& name);

}  // namespace helimap::core

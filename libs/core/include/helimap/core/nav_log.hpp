// The nav log CSV (docs/formats.md): header t,north,east,down,roll,pitch,yaw;
// t in s on the laser capture's clock; down negative above ground; yaw wraps
// at ±pi. Bad rows are reported with their line number and skipped, never loaded.
#pragma once

#include <string>
#include <vector>

namespace helimap::core {

struct NavLog {
  struct Row {
    double t, n, e, d, roll, pitch, yaw;
  };
  std::vector<Row> rows;
  std::vector<std::string> errors;  // "nav.csv:17: ..." per rejected line
};
NavLog parseNavLog(const std::string& text, const std::string& name);

}  // namespace helimap::core

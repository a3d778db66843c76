// helimap-mapctl's parsed command line, shared by its command files.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace helimap_mapctl {
struct Args {
  std::vector<std::string> pos;
  std::map<std::string, std::string> opt;
  bool json = false;
};
}  // namespace helimap_mapctl

// The launcher's log multiplexer: bytes from each process's pipe, cut into
// whole lines and prefixed "[label] ", so lines of different processes never
// interleave mid-line. Pure; the supervisor feeds it what it reads.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace helimap::launch {

class LineMux {
 public:
  // The complete lines in `data` (with what was held back before), prefixed.
  std::vector<std::string> feed(const std::string& label, const char* data, size_t n) {
    std::string& p = partial_[label];
    p.append(data, n);
    std::vector<std::string> out;
    size_t start = 0, pos;
    while ((pos = p.find('\n', start)) != std::string::npos) {
      out.push_back("[" + label + "] " + p.substr(start, pos - start));
      start = pos + 1;
    }
    p.erase(0, start);
    return out;
  }
  // A last line without its newline (the process ended).
  std::vector<std::string> flush(const std::string& label) {
    std::vector<std::string> out;
    auto it = partial_.find(label);
    if (it != partial_.end() && !it->second.empty()) out.push_back("[" + label + "] " + it->second);
    partial_.erase(label);
    return out;
  }

 private:
  std::map<std::string, std::string> partial_;
};

}  // namespace helimap::launch

// <out>/metrics.csv: what a mission's processes and maps cost over time, for
// helimap-mapctl report's plots and for anyone's own (pandas, a spreadsheet).
// Long format, one row per figure and second: t_s (mission seconds), name
// (a process label such as local_mapper.2, or map:shared / map:<vehicle>),
// metric, value. Process metrics: cpu_s (user + system so far, restarts
// included), rss_kb (resident now). Map metrics (MapStats): leaves,
// memory_bytes. Rows are flushed every second: a crash keeps what was written.
#pragma once

#include <sys/types.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>

namespace helimap::launch {

struct ProcUsage {
  double cpu_s = 0;  // user + system
  long rss_kb = 0;
};

// From /proc/<pid>/stat and /proc/<pid>/statm; nullopt when the process is gone.
inline std::optional<ProcUsage> procUsage(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(stat, line)) return std::nullopt;
  // the command name (field 2) is in parentheses and may hold spaces: fields after the last ')'
  const auto close = line.rfind(')');
  if (close == std::string::npos) return std::nullopt;
  std::istringstream rest(line.substr(close + 1));
  std::string f;
  unsigned long long utime = 0, stime = 0;
  for (int field = 3; rest >> f; ++field) {
    if (field == 14) utime = std::strtoull(f.c_str(), nullptr, 10);
    if (field == 15) {
      stime = std::strtoull(f.c_str(), nullptr, 10);
      break;
    }
  }
  const long tick = sysconf(_SC_CLK_TCK), page_kb = sysconf(_SC_PAGESIZE) / 1024;
  ProcUsage u;
  u.cpu_s = static_cast<double>(utime + stime) / static_cast<double>(tick > 0 ? tick : 100);
  std::ifstream statm("/proc/" + std::to_string(pid) + "/statm");
  long size = 0, resident = 0;
  if (statm >> size >> resident) u.rss_kb = resident * page_kb;
  return u;
}

class MetricsLog {
 public:
  // "e": close-on-exec, the processes the launcher starts do not inherit it
  explicit MetricsLog(const std::string& path) : f_(std::fopen(path.c_str(), "we")) {
    if (f_) std::fputs("t_s,name,metric,value\n", f_);
  }
  MetricsLog(const MetricsLog&) = delete;
  MetricsLog& operator=(const MetricsLog&) = delete;
  ~MetricsLog() {
    if (f_) std::fclose(f_);
  }
  [[nodiscard]] bool ok() const { return f_ != nullptr; }
  // seconds to the millisecond; counts (leaves, bytes, kB) as whole numbers
  void row(double t_s, const std::string& name, const char* metric, double value, bool whole = false) {
    if (f_) std::fprintf(f_, whole ? "%.3f,%s,%s,%.0f\n" : "%.3f,%s,%s,%.3f\n", t_s, name.c_str(), metric, value);
  }
  void flush() {
    if (f_) std::fflush(f_);
  }

 private:
  std::FILE* f_;
};

}  // namespace helimap::launch

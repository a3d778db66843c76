// summary.json of a mission: what each process cost and how it ended.
#pragma once

#include <sstream>
#include <string>
#include <vector>

namespace helimap::launch {

struct ProcessRecord {
  std::string label;
  int restarts = 0;
  double cpu_user_s = 0, cpu_sys_s = 0;
  long max_rss_kb = 0;
  std::string state;  // "finished", "stopped", "failed"
};

// latency_json: LatencyTable::json() (per vehicle stamp -> local / shared map), "[]" for none;
// security: 1 DDS Security on, 0 off, -1 not recorded.
inline std::string summaryJson(const std::string& mission, double wall_s, const std::vector<ProcessRecord>& ps,
                               const std::string& latency_json = "[]", int security = -1) {
  std::ostringstream js;
  js << "{\n  \"mission\": \"" << mission << "\",\n  \"wall_s\": " << wall_s << ",\n  \"processes\": [\n";
  for (size_t i = 0; i < ps.size(); ++i) {
    const auto& p = ps[i];
    js << "    {\"name\": \"" << p.label << "\", \"restarts\": " << p.restarts << ", \"cpu_user_s\": " << p.cpu_user_s
       << ", \"cpu_sys_s\": " << p.cpu_sys_s << ", \"max_rss_kb\": " << p.max_rss_kb << ", \"state\": \"" << p.state
       << "\"}" << (i + 1 < ps.size() ? ",\n" : "\n");
  }
  js << "  ],\n  \"latency\": " << latency_json;
  if (security >= 0) js << ",\n  \"security\": " << (security ? "true" : "false");
  js << "\n}\n";
  return js.str();
}

}  // namespace helimap::launch

// A planner's view of the live map: is the way ahead clear? (docs/user-guide.md)
// usage: helimap-example-live-query N E D DN DE DD   (position and heading, NED)
#include <helimap/live/live.hpp>

#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
  if (argc != 7) return 2;
  using namespace helimap;
  const char* d = std::getenv("HELIMAP_DOMAIN");
  dds::Participant p(d ? std::atoi(d) : 0);
  live::QueryClient map(p);
  map.waitForServer(std::chrono::seconds(5));
  core::QueryRequest q;
  q.kind = core::QueryKind::kRay;
  q.point = {std::atof(argv[1]), std::atof(argv[2]), std::atof(argv[3])};
  q.point2 = {std::atof(argv[4]), std::atof(argv[5]), std::atof(argv[6])};
  q.range_m = 30;
  const auto r = map.call(0, q, std::chrono::milliseconds(500));  // map 0: the shared map
  if (r.timed_out || r.answer.error != core::QueryError::kOk)
    return std::fprintf(stderr, "%s\n", r.answer.error_text.c_str()), 1;
  if (r.answer.found)
    std::printf("obstacle %.1f m ahead (map version %llu)\n", r.answer.distance_m, (unsigned long long)r.map_version);
  else
    std::printf("clear for 30 m (map version %llu)\n", (unsigned long long)r.map_version);
  return 0;
}

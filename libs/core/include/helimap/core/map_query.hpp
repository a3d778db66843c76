// Map queries, answered on a kd-tree (the shared map, a replica, a vehicle's
// global map) or on a local window, with the request validated first: every
// request is answered, a bad one with an error saying what is wrong, never a
// crash or an unbounded computation. Pure; the DDS side is libs/live.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/local_map.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace helimap::core {

enum class QueryKind : uint8_t { kPoint = 0, kBox = 1, kRay = 2, kClearance = 3, kPath = 4 };
enum class QueryError : int32_t {
  kOk = 0,
  kBadRequest = 1,
  kUnknownMap = 2,
  kUnsupported = 3,
  kNotReady = 4,
  kTooBig = 5,
  kBusy = 6  // the asking peer has used its share of the server (live::QueryBudget)
};
const char* toString(QueryKind k);

struct QueryRequest {
  QueryKind kind = QueryKind::kPoint;
  Vec3 point = Vec3::Zero();   // point / box lo / ray origin / path start (NED m)
  Vec3 point2 = Vec3::Zero();  // box hi / ray direction / path goal
  double range_m = 0;          // ray: max range; clearance: radius
  double clearance_m = 0;      // path: margin kept from occupied cells
  bool unknown_is_free = false;
};

struct QueryAnswer {
  QueryError error = QueryError::kOk;
  std::string error_text;
  bool found = false;
  int32_t value = 0;
  Box cell{Vec3::Zero(), Vec3::Zero()};
  double distance_m = 0;
  uint64_t occupied = 0, free = 0, unknown = 0;  // box: cells (local) or leaves (tree)
  double occupied_volume_m3 = 0;
  std::vector<Vec3> path;
};

// What one request may cost at most.
struct QueryLimits {
  double max_abs_coord_m = 1e5;    // every coordinate
  double max_range_m = 1000;       // ray range, clearance radius
  double max_box_volume_m3 = 1e6;  // box statistics
  double max_clearance_m = 50;     // path margin
  double max_path_span_m = 2000;   // start to goal
  size_t max_path_cells = 4'000'000;
};

// The error text of a request that must not be answered; nullopt when fine.
std::optional<std::string> validate(const QueryRequest& r, const QueryLimits& lim = {});

// Answers on a kd-tree (value > 0 occupied, < 0 free, 0 unknown).
QueryAnswer answer(const KdTree& map, const QueryRequest& r, const QueryLimits& lim = {});
// Answers on a local window's fused view (own evidence where its sensor
// observed, else the prior read back from the shared map): point, box, ray,
// clearance (a path is kUnsupported: plan on the shared map).
QueryAnswer answer(const LocalMap& map, const QueryRequest& r, const QueryLimits& lim = {});

}  // namespace helimap::core

#include "helimap/core/planner.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>

namespace helimap::core {

std::optional<Plan> planPath(const KdTree& map, const Vec3& start, const Vec3& goal, const PlanOptions& o) {
  if (!(o.resolution_m > 0) || !(o.clearance_m >= 0) || !start.allFinite() || !goal.allFinite())
    throw std::invalid_argument("plan: resolution must be > 0, clearance >= 0, start and goal finite");
  const double r = o.resolution_m;
  const double vm = o.vertical_margin_m >= 0 ? o.vertical_margin_m : o.margin_box_m;
  const Vec3 m(o.margin_box_m, o.margin_box_m, vm);
  const Vec3 lo = start.cwiseMin(goal) - m;
  const Vec3 hi = start.cwiseMax(goal) + m;
  int n[3];
  for (int i = 0; i < 3; ++i) n[i] = std::max(1, static_cast<int>(std::ceil((hi[i] - lo[i]) / r)));
  const size_t cells = size_t(n[0]) * n[1] * n[2];
  if (cells > o.max_cells)
    throw std::invalid_argument("plan: the search grid would have " + std::to_string(cells) + " cells");
  auto idx = [&](int x, int y, int z) { return (size_t(x) * n[1] + y) * n[2] + z; };
  // 0 free, 1 obstacle (occupied, or unknown when blocked)
  std::vector<uint8_t> blocked(cells, o.unknown_is_free ? 0 : 1);
  std::vector<uint8_t> occupied(cells, 0);
  Box region{lo, lo + r * Vec3(n[0], n[1], n[2])};
  const bool band = o.obstacle_band_m > 0;
  if (band) {
    region.lo.z() -= o.obstacle_band_m;
    region.hi.z() += o.obstacle_band_m;
  }
  map.leavesInBox(region, [&](const Leaf& l) {
    int a[3], b[3];
    for (int i = 0; i < 3; ++i) {
      a[i] = std::max(0, static_cast<int>(std::floor((l.box.lo[i] - lo[i]) / r)));
      b[i] = std::min(n[i], static_cast<int>(std::ceil((l.box.hi[i] - lo[i]) / r)));
    }
    if (band && l.value > o.occupied_threshold) {  // an obstacle in the band blocks the whole column of the slab
      a[2] = 0;
      b[2] = n[2];
    }
    if (a[2] >= b[2]) return;
    for (int x = a[0]; x < b[0]; ++x)
      for (int y = a[1]; y < b[1]; ++y)
        for (int z = a[2]; z < b[2]; ++z) {
          const size_t k = idx(x, y, z);
          if (l.value > o.occupied_threshold) {
            occupied[k] = 1;
          } else if (l.value < 0 && !occupied[k]) {
            blocked[k] = 0;  // known free
          }
        }
  });
  // dilate the obstacles by the clearance (a ball, by brute force over offsets)
  const int c = static_cast<int>(std::ceil(o.clearance_m / r));
  std::vector<std::array<int, 3>> ball;
  for (int dx = -c; dx <= c; ++dx)
    for (int dy = -c; dy <= c; ++dy)
      for (int dz = -c; dz <= c; ++dz)
        if (std::sqrt(double(dx * dx + dy * dy + dz * dz)) * r <= o.clearance_m + 1e-9) ball.push_back({dx, dy, dz});
  for (int x = 0; x < n[0]; ++x)
    for (int y = 0; y < n[1]; ++y)
      for (int z = 0; z < n[2]; ++z) {
        if (!occupied[idx(x, y, z)]) continue;
        for (const auto& d : ball) {
          const int a = x + d[0], b = y + d[1], e = z + d[2];
          if (a >= 0 && a < n[0] && b >= 0 && b < n[1] && e >= 0 && e < n[2]) blocked[idx(a, b, e)] = 1;
        }
      }
  auto cellOf = [&](const Vec3& p, int out[3]) {
    for (int i = 0; i < 3; ++i) out[i] = std::clamp(static_cast<int>(std::floor((p[i] - lo[i]) / r)), 0, n[i] - 1);
  };
  int s[3], g[3];
  cellOf(start, s);
  cellOf(goal, g);
  // where the vehicle is, it can be: a free ball around the start (what its own
  // sensor reports right next to it is noise, and it must be able to leave)
  if (o.start_free_radius_m > 0) {
    const int k = static_cast<int>(std::ceil(o.start_free_radius_m / r));
    for (int x = std::max(0, s[0] - k); x <= std::min(n[0] - 1, s[0] + k); ++x)
      for (int y = std::max(0, s[1] - k); y <= std::min(n[1] - 1, s[1] + k); ++y)
        for (int z = std::max(0, s[2] - k); z <= std::min(n[2] - 1, s[2] + k); ++z)
          if (std::sqrt(double((x - s[0]) * (x - s[0]) + (y - s[1]) * (y - s[1]) + (z - s[2]) * (z - s[2]))) * r <=
              o.start_free_radius_m)
            blocked[idx(x, y, z)] = 0;
  }
  if (blocked[idx(s[0], s[1], s[2])] || blocked[idx(g[0], g[1], g[2])]) return std::nullopt;
  // A* over 26-neighbours
  std::vector<float> cost(cells, std::numeric_limits<float>::infinity());
  std::vector<uint32_t> parent(cells, UINT32_MAX);
  using Item = std::pair<float, uint32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  auto h = [&](int x, int y, int z) {
    return static_cast<float>(
        std::sqrt(double((x - g[0]) * (x - g[0]) + (y - g[1]) * (y - g[1]) + (z - g[2]) * (z - g[2]))));
  };
  const uint32_t si = static_cast<uint32_t>(idx(s[0], s[1], s[2])), gi = static_cast<uint32_t>(idx(g[0], g[1], g[2]));
  cost[si] = 0;
  open.push({h(s[0], s[1], s[2]), si});
  Plan plan;
  while (!open.empty()) {
    const auto [f, k] = open.top();
    open.pop();
    if (k == gi) break;
    const int z = static_cast<int>(k % n[2]), y = static_cast<int>((k / n[2]) % n[1]),
              x = static_cast<int>(k / (size_t(n[1]) * n[2]));
    if (f - h(x, y, z) > cost[k] + 1e-4f) continue;  // stale
    ++plan.expanded;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          if (!dx && !dy && !dz) continue;
          const int a = x + dx, b = y + dy, e = z + dz;
          if (a < 0 || a >= n[0] || b < 0 || b >= n[1] || e < 0 || e >= n[2]) continue;
          const uint32_t j = static_cast<uint32_t>(idx(a, b, e));
          if (blocked[j]) continue;
          const float nc = cost[k] + static_cast<float>(std::sqrt(double(dx * dx + dy * dy + dz * dz)));
          if (nc < cost[j]) {
            cost[j] = nc;
            parent[j] = k;
            open.push({nc + h(a, b, e), j});
          }
        }
  }
  if (parent[gi] == UINT32_MAX && gi != si) return std::nullopt;
  std::vector<Vec3> cellsPath;
  for (uint32_t k = gi;; k = parent[k]) {
    const int z = static_cast<int>(k % n[2]), y = static_cast<int>((k / n[2]) % n[1]),
              x = static_cast<int>(k / (size_t(n[1]) * n[2]));
    cellsPath.push_back(lo + r * Vec3(x + 0.5, y + 0.5, z + 0.5));
    if (k == si) break;
  }
  std::reverse(cellsPath.begin(), cellsPath.end());
  cellsPath.front() = start;
  cellsPath.back() = goal;
  // line-of-sight simplification over the blocked grid
  auto clear = [&](const Vec3& a, const Vec3& b) {
    const double len = (b - a).norm();
    const int steps = std::max(1, static_cast<int>(std::ceil(len / (0.25 * r))));
    for (int i = 0; i <= steps; ++i) {
      int q[3];
      cellOf(a + (b - a) * (double(i) / steps), q);
      if (blocked[idx(q[0], q[1], q[2])]) return false;
    }
    return true;
  };
  plan.waypoints.push_back(cellsPath.front());
  size_t i = 0;
  while (i + 1 < cellsPath.size()) {
    size_t j = cellsPath.size() - 1;
    while (j > i + 1 && !clear(cellsPath[i], cellsPath[j])) --j;
    plan.waypoints.push_back(cellsPath[j]);
    i = j;
  }
  for (size_t k = 1; k < plan.waypoints.size(); ++k)
    plan.length_m += (plan.waypoints[k] - plan.waypoints[k - 1]).norm();
  return plan;
}

}  // namespace helimap::core

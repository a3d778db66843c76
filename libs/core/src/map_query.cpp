#include "helimap/core/map_query.hpp"

#include "helimap/core/planner.hpp"

#include <cmath>

namespace helimap::core {

const char* toString(QueryKind k) {
  switch (k) {
    case QueryKind::kPoint:
      return "point";
    case QueryKind::kBox:
      return "box";
    case QueryKind::kRay:
      return "ray";
    case QueryKind::kClearance:
      return "clearance";
    case QueryKind::kPath:
      return "path";
  }
  return "?";
}

namespace {

QueryAnswer fail(QueryError e, std::string text) {
  QueryAnswer a;
  a.error = e;
  a.error_text = std::move(text);
  return a;
}

bool finiteIn(const Vec3& v, double lim) {
  return v.allFinite() && v.cwiseAbs().maxCoeff() <= lim;
}

}  // namespace

std::optional<std::string> validate(const QueryRequest& r, const QueryLimits& lim) {
  if (static_cast<uint8_t>(r.kind) > static_cast<uint8_t>(QueryKind::kPath))
    return "unknown query kind " + std::to_string(static_cast<int>(r.kind));
  if (!finiteIn(r.point, lim.max_abs_coord_m))
    return "point must be finite and within " + std::to_string(static_cast<long>(lim.max_abs_coord_m)) + " m";
  const bool uses2 = r.kind == QueryKind::kBox || r.kind == QueryKind::kRay || r.kind == QueryKind::kPath;
  if (uses2 && !finiteIn(r.point2, lim.max_abs_coord_m))
    return "point2 must be finite and within " + std::to_string(static_cast<long>(lim.max_abs_coord_m)) + " m";
  switch (r.kind) {
    case QueryKind::kPoint:
      break;
    case QueryKind::kBox: {
      const Vec3 d = r.point2 - r.point;
      if ((d.array() <= 0).any()) return "box: point2 must exceed point on every axis";
      if (d.prod() > lim.max_box_volume_m3)
        return "box: larger than " + std::to_string(static_cast<long>(lim.max_box_volume_m3)) + " m^3";
      break;
    }
    case QueryKind::kRay:
      if (r.point2.norm() < 1e-9) return "ray: the direction must not be zero";
      [[fallthrough]];
    case QueryKind::kClearance:
      if (!std::isfinite(r.range_m) || r.range_m <= 0 || r.range_m > lim.max_range_m)
        return std::string(toString(r.kind)) + ": range_m must be in (0, " +
               std::to_string(static_cast<long>(lim.max_range_m)) + "]";
      break;
    case QueryKind::kPath:
      if (!std::isfinite(r.clearance_m) || r.clearance_m < 0 || r.clearance_m > lim.max_clearance_m)
        return "path: clearance_m must be in [0, " + std::to_string(static_cast<long>(lim.max_clearance_m)) + "]";
      if ((r.point2 - r.point).norm() > lim.max_path_span_m)
        return "path: start and goal farther apart than " + std::to_string(static_cast<long>(lim.max_path_span_m)) +
               " m";
      break;
  }
  return std::nullopt;
}

QueryAnswer answer(const KdTree& map, const QueryRequest& r, const QueryLimits& lim) {
  if (auto e = validate(r, lim)) return fail(QueryError::kBadRequest, *e);
  QueryAnswer a;
  switch (r.kind) {
    case QueryKind::kPoint: {
      const auto l = map.leafAt(r.point);
      a.found = l.has_value();
      if (l) {
        a.value = l->value;
        a.cell = l->box;
      }
      break;
    }
    case QueryKind::kBox: {
      const Box b{r.point, r.point2};
      map.leavesInBox(b, [&](const Leaf& l) {
        const Box i{b.lo.cwiseMax(l.box.lo), b.hi.cwiseMin(l.box.hi)};
        if (!i.valid()) return;
        if (l.value > 0) {
          ++a.occupied;
          a.occupied_volume_m3 += i.volume();
        } else if (l.value < 0) {
          ++a.free;
        } else {
          ++a.unknown;
        }
      });
      a.found = a.occupied + a.free + a.unknown > 0;
      break;
    }
    case QueryKind::kRay: {
      const auto h = map.raycast(r.point, r.point2.normalized(), r.range_m);
      a.found = h.has_value();
      if (h) {
        a.distance_m = h->distance_m;
        a.value = h->leaf.value;
        a.cell = h->leaf.box;
      }
      break;
    }
    case QueryKind::kClearance: {
      const auto c = map.clearance(r.point, r.range_m);
      a.found = c.has_value();
      if (c) a.distance_m = *c;
      break;
    }
    case QueryKind::kPath: {
      PlanOptions po;
      po.clearance_m = r.clearance_m;
      po.unknown_is_free = r.unknown_is_free;
      po.resolution_m = std::max(0.5, map.options().min_cell_size_m);
      po.max_cells = lim.max_path_cells;
      try {
        const auto p = planPath(map, r.point, r.point2, po);
        a.found = p.has_value();
        if (p) {
          a.path = p->waypoints;
          a.distance_m = p->length_m;
        }
      } catch (const std::exception& e) {
        return fail(QueryError::kTooBig, std::string("path: ") + e.what());
      }
      break;
    }
  }
  return a;
}

QueryAnswer answer(const LocalMap& map, const QueryRequest& r, const QueryLimits& lim) {
  if (auto e = validate(r, lim)) return fail(QueryError::kBadRequest, *e);
  if (!map.placed()) return fail(QueryError::kNotReady, "the local window is not placed yet (no pose)");
  const double cs = map.options().cell_size_m;
  const Vec3 o = map.origin();
  const auto& dims = map.options().dims;
  auto index = [&](const Vec3& p, Idx3& g) {
    for (int i = 0; i < 3; ++i) {
      const double f = std::floor((p[i] - o[i]) / cs);
      if (f < 0 || f >= dims[i]) return false;
      g[i] = static_cast<int>(f);
    }
    return true;
  };
  QueryAnswer a;
  switch (r.kind) {
    case QueryKind::kPoint: {
      Idx3 g;
      a.found = index(r.point, g);
      if (a.found) {
        a.value = map.fused(g);
        a.cell = map.cellBox(g);
      }
      break;
    }
    case QueryKind::kBox: {
      Idx3 lo{0, 0, 0}, hi{0, 0, 0};
      for (int i = 0; i < 3; ++i) {
        lo[i] = std::max(0, static_cast<int>(std::floor((r.point[i] - o[i]) / cs)));
        hi[i] = std::min(dims[i], static_cast<int>(std::ceil((r.point2[i] - o[i]) / cs)));
      }
      for (int x = lo[0]; x < hi[0]; ++x)
        for (int y = lo[1]; y < hi[1]; ++y)
          for (int z = lo[2]; z < hi[2]; ++z) {
            const int32_t v = map.fused({x, y, z});
            if (v > 0) {
              ++a.occupied;
              a.occupied_volume_m3 += cs * cs * cs;
            } else if (v < 0) {
              ++a.free;
            } else {
              ++a.unknown;
            }
          }
      a.found = a.occupied + a.free + a.unknown > 0;
      break;
    }
    case QueryKind::kRay: {
      // exact traversal of the grid (Amanatides-Woo), from the origin's cell on
      const Vec3 d = r.point2.normalized();
      Vec3 p = r.point;
      double t = 0;
      Idx3 g;
      if (!index(p, g)) {
        // enter the window first (slab clipping)
        double t0 = 0, t1 = r.range_m;
        for (int i = 0; i < 3; ++i) {
          const double lo = o[i], hi = o[i] + dims[i] * cs;
          if (std::abs(d[i]) < 1e-12) {
            if (p[i] < lo || p[i] >= hi) t0 = t1 + 1;
            continue;
          }
          double a0 = (lo - p[i]) / d[i], a1 = (hi - p[i]) / d[i];
          if (a0 > a1) std::swap(a0, a1);
          t0 = std::max(t0, a0);
          t1 = std::min(t1, a1);
        }
        if (t0 > t1) break;
        t = t0 + 1e-9;
        if (!index(p + t * d, g)) break;
      }
      int step[3];
      double tmax[3], tdelta[3];
      const Vec3 q = p + t * d;
      for (int i = 0; i < 3; ++i) {
        step[i] = d[i] > 0 ? 1 : (d[i] < 0 ? -1 : 0);
        const double edge = o[i] + (g[i] + (step[i] > 0 ? 1 : 0)) * cs;
        tmax[i] = step[i] ? t + (edge - q[i]) / d[i] : 1e300;
        tdelta[i] = step[i] ? cs / std::abs(d[i]) : 1e300;
      }
      double entry = t;
      for (;;) {
        if (entry > r.range_m) break;
        const int32_t v = map.fused(g);
        if (v > 0) {
          a.found = true;
          a.value = v;
          a.cell = map.cellBox(g);
          a.distance_m = entry;
          break;
        }
        const int k = tmax[0] < tmax[1] ? (tmax[0] < tmax[2] ? 0 : 2) : (tmax[1] < tmax[2] ? 1 : 2);
        entry = tmax[k];
        g[k] += step[k];
        if (g[k] < 0 || g[k] >= dims[k]) break;
        tmax[k] += tdelta[k];
      }
      break;
    }
    case QueryKind::kClearance: {
      const int rc = static_cast<int>(std::ceil(r.range_m / cs));
      Idx3 c;
      const bool inside = index(r.point, c);
      if (!inside) {
        for (int i = 0; i < 3; ++i) c[i] = static_cast<int>(std::floor((r.point[i] - o[i]) / cs));
      }
      double best = r.range_m + 1;
      for (int x = std::max(0, c[0] - rc); x < std::min(dims[0], c[0] + rc + 1); ++x)
        for (int y = std::max(0, c[1] - rc); y < std::min(dims[1], c[1] + rc + 1); ++y)
          for (int z = std::max(0, c[2] - rc); z < std::min(dims[2], c[2] + rc + 1); ++z) {
            if (map.fused({x, y, z}) <= 0) continue;
            const Box b = map.cellBox({x, y, z});
            const Vec3 n = r.point.cwiseMax(b.lo).cwiseMin(b.hi);  // nearest point of the cell
            best = std::min(best, (n - r.point).norm());
          }
      a.found = best <= r.range_m;
      if (a.found) a.distance_m = best;
      break;
    }
    case QueryKind::kPath:
      return fail(QueryError::kUnsupported,
                  "path queries are answered on the shared map (map 0), not on a local window");
  }
  return a;
}

}  // namespace helimap::core

#include "helimap/core/world.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace helimap::core {

World World::at(double t_s) const {
  World w = *this;
  w.buildings.clear();
  for (const auto& b : buildings)
    if (b.presentAt(t_s)) w.buildings.push_back(b);
  return w;
}

bool World::timed() const {
  return std::any_of(buildings.begin(), buildings.end(), [](const Building& b) {
    return std::isfinite(b.present_from_s) || std::isfinite(b.present_until_s);
  });
}

std::optional<double> World::raycast(const Vec3& o, const Vec3& d, double max_range, double t_s) const {
  double best = max_range;
  bool found = false;
  // ground plane z = ground_down (down positive): reached when moving down
  if (d.z() > 1e-12 && o.z() < ground_down) {
    const double t = (ground_down - o.z()) / d.z();
    if (t >= 0 && t <= best) {
      best = t;
      found = true;
    }
  }
  for (const auto& b : buildings) {
    if (!b.presentAt(t_s)) continue;
    const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
    // into the building frame: u along length, v along width
    const double px = o.x() - b.center_n, py = o.y() - b.center_e;
    const Vec3 lo(-b.length / 2, -b.width / 2, b.top(ground_down));
    const Vec3 hi(b.length / 2, b.width / 2, b.bottom(ground_down));
    const Vec3 po(c * px + s * py, -s * px + c * py, o.z());
    const Vec3 pd(c * d.x() + s * d.y(), -s * d.x() + c * d.y(), d.z());
    double t0 = 0, t1 = best;
    bool hit = true;
    for (int i = 0; i < 3 && hit; ++i) {
      if (std::abs(pd[i]) < 1e-15) {
        if (po[i] < lo[i] || po[i] > hi[i]) hit = false;
        continue;
      }
      double ta = (lo[i] - po[i]) / pd[i], tb = (hi[i] - po[i]) / pd[i];
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
      if (t0 > t1) hit = false;
    }
    if (hit && t0 <= best) {
      best = t0;
      found = true;
    }
  }
  if (!found) return std::nullopt;
  return best;
}

bool World::solid(const Vec3& p) const {
  if (p.z() >= ground_down) return true;
  for (const auto& b : buildings) {
    const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
    const double px = p.x() - b.center_n, py = p.y() - b.center_e;
    const double u = c * px + s * py, v = -s * px + c * py;
    if (std::abs(u) <= b.length / 2 && std::abs(v) <= b.width / 2 && p.z() >= b.top(ground_down) &&
        p.z() <= b.bottom(ground_down))
      return true;
  }
  return false;
}

bool World::touches(const Box& bx) const {
  if (bx.lo.z() <= ground_down && bx.hi.z() >= ground_down) return true;
  for (const auto& b : buildings) {
    if (bx.hi.z() < b.top(ground_down) || bx.lo.z() > b.bottom(ground_down)) continue;
    // separating axis test of two rectangles in the horizontal plane
    const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
    const Eigen::Vector2d ctr(b.center_n, b.center_e);
    const Eigen::Vector2d ax_u(c, s), ax_v(-s, c);
    const Eigen::Vector2d bc(0.5 * (bx.lo.x() + bx.hi.x()), 0.5 * (bx.lo.y() + bx.hi.y()));
    const Eigen::Vector2d bh(0.5 * (bx.hi.x() - bx.lo.x()), 0.5 * (bx.hi.y() - bx.lo.y()));
    const Eigen::Vector2d dlt = ctr - bc;
    auto sep = [&](const Eigen::Vector2d& axis) {
      const double ra = bh.x() * std::abs(axis.x()) + bh.y() * std::abs(axis.y());
      const double rb = b.length / 2 * std::abs(axis.dot(ax_u)) + b.width / 2 * std::abs(axis.dot(ax_v));
      return std::abs(dlt.dot(axis)) > ra + rb;
    };
    if (sep({1, 0}) || sep({0, 1}) || sep(ax_u) || sep(ax_v)) continue;
    return true;
  }
  return false;
}

Box World::bounds() const {
  Box b{Vec3(0, 0, ground_down), Vec3(0, 0, ground_down)};
  bool first = true;
  for (const auto& x : buildings) {
    const double r = 0.5 * std::hypot(x.length, x.width);
    const Vec3 lo(x.center_n - r, x.center_e - r, x.top(ground_down));
    const Vec3 hi(x.center_n + r, x.center_e + r, ground_down);
    if (first) {
      b = {lo, hi};
      first = false;
    } else {
      b.lo = b.lo.cwiseMin(lo);
      b.hi = b.hi.cwiseMax(hi);
    }
  }
  return b;
}

void World::validate() const {
  if (!std::isfinite(ground_down)) throw std::invalid_argument("world: ground.down must be finite");
  for (const auto& b : buildings) {
    if (!(b.length > 0 && b.width > 0 && b.height > 0) || !std::isfinite(b.center_n) || !std::isfinite(b.center_e) ||
        !std::isfinite(b.yaw_rad) || !(b.base >= 0) || !std::isfinite(b.base) ||
        !(b.present_from_s < b.present_until_s))
      throw std::invalid_argument("world: building '" + b.name +
                                  "' needs finite center/yaw, positive size, base >= 0 and "
                                  "present_s [from, until) with from < until");
  }
}

}  // namespace helimap::core

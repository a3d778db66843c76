#include "helimap/core/position_fix.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <unordered_set>

namespace helimap::core {

namespace {

void require(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

// The squared distance transform of one line (Felzenszwalb and Huttenlocher,
// "Distance Transforms of Sampled Functions"): d[q] = min_p (q - p)^2 + f[p],
// in grid units, and ds[q] the owner fs[p] of the minimising p. v, z: scratch
// of n and n + 1. Points with f = inf are never a parabola's vertex.
void edt1d(const double* f, const int32_t* fs, double* d, int32_t* ds, int n, int* v, double* z) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (!std::isfinite(f[q])) continue;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInf;
      z[1] = kInf;
      continue;
    }
    double s = 0;
    for (;;) {
      const int p = v[k];
      s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * (q - p));
      if (s <= z[k] && k > 0) {
        --k;
        continue;
      }
      break;
    }
    if (s <= z[k]) {  // k == 0: the new parabola lies below the only one everywhere
      v[0] = q;
      continue;
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  if (k < 0) {  // no vertex on this line
    for (int q = 0; q < n; ++q) {
      d[q] = kInf;
      ds[q] = -1;
    }
    return;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const double dq = q - v[k];
    d[q] = dq * dq + f[v[k]];
    ds[q] = fs[v[k]];
  }
}

bool finite(const Mat3& m) {
  return m.allFinite();
}

}  // namespace

std::string_view toString(FixStatus s) {
  switch (s) {
    case FixStatus::kOk:
      return "ok";
    case FixStatus::kTooFewPoints:
      return "too_few_points";
    case FixStatus::kEmptyMap:
      return "empty_map";
    case FixStatus::kTooFewInliers:
      return "too_few_inliers";
    case FixStatus::kDegenerate:
      return "degenerate";
    case FixStatus::kAmbiguous:
      return "ambiguous";
  }
  return "unknown";
}

std::string_view toString(FuseResult r) {
  switch (r) {
    case FuseResult::kFused:
      return "fused";
    case FuseResult::kGated:
      return "fix_gated";
    case FuseResult::kTooOld:
      return "fix_too_old";
    case FuseResult::kNotDegraded:
      return "fix_not_degraded";
    case FuseResult::kBadFix:
      return "bad_fix";
  }
  return "unknown";
}

void DistanceFieldOptions::validate() const {
  require(std::isfinite(cell_m) && cell_m >= 0.01 && cell_m <= 10, "field.cell_m must be in [0.01, 10]");
  require(std::isfinite(truncation_m) && truncation_m >= cell_m && truncation_m <= 100,
          "field.truncation_m must be in [cell_m, 100]");
  require(max_cells >= 8, "field.max_cells must be at least 8");
}

void RegistrationOptions::validate() const {
  require(std::isfinite(max_offset_m) && max_offset_m >= 0 && max_offset_m <= 100, "max_offset_m must be in [0, 100]");
  require(std::isfinite(max_offset_down_m) && max_offset_down_m >= 0 && max_offset_down_m <= 100,
          "max_offset_down_m must be in [0, 100]");
  require(std::isfinite(coarse_step_m) && coarse_step_m >= 0.05 && coarse_step_m <= 10,
          "coarse_step_m must be in [0.05, 10]");
  require((max_offset_m / coarse_step_m + 1) * (max_offset_m / coarse_step_m + 1) *
                  (max_offset_down_m / coarse_step_m + 1) <=
              1e6,
          "max_offset_m / coarse_step_m gives more than a million coarse offsets");
  require(std::isfinite(inlier_m) && inlier_m > 0 && inlier_m <= 10, "inlier_m must be in (0, 10]");
  require(min_inlier_ratio >= 0 && min_inlier_ratio <= 1, "min_inlier_ratio must be in [0, 1]");
  require(min_points >= 4, "min_points must be at least 4");
  require(max_points >= min_points, "max_points must be at least min_points");
  require(max_iterations >= 1 && max_iterations <= 1000, "max_iterations must be in [1, 1000]");
  require(std::isfinite(prior_sigma_m) && prior_sigma_m > 0, "prior_sigma_m must be positive");
  require(std::isfinite(point_sigma_m) && point_sigma_m > 0, "point_sigma_m must be positive");
  require(std::isfinite(independent_cell_m) && independent_cell_m > 0, "independent_cell_m must be positive");
  require(std::isfinite(max_sigma_m) && max_sigma_m > 0, "max_sigma_m must be positive");
  require(std::isfinite(ambiguity_ratio) && ambiguity_ratio >= 1, "ambiguity_ratio must be at least 1");
}

void PositionFixerOptions::validate() const {
  field.validate();
  registration.validate();
  require(std::isfinite(window_s) && window_s > 0 && window_s <= 60, "window_s must be in (0, 60]");
  require(std::isfinite(field_margin_m) && field_margin_m >= 0 && field_margin_m <= 1000,
          "field_margin_m must be in [0, 1000]");
}

void FixFusionOptions::validate() const {
  require(std::isfinite(drift_rate_mps) && drift_rate_mps > 0, "drift_rate_mps must be positive");
  require(std::isfinite(drift_rate_down_mps) && drift_rate_down_mps > 0, "drift_rate_down_mps must be positive");
  require(std::isfinite(gate_sigma) && gate_sigma > 0, "gate_sigma must be positive");
  require(std::isfinite(release_s) && release_s > 0, "release_s must be positive");
  require(std::isfinite(max_fix_age_s) && max_fix_age_s > 0, "max_fix_age_s must be positive");
  require(std::isfinite(max_fix_sigma_m) && max_fix_sigma_m > 0, "max_fix_sigma_m must be positive");
}

// ---- the distance field ----------------------------------------------------

DistanceField DistanceField::fromCentres(std::span<const Vec3> centres, const Box& region,
                                         const DistanceFieldOptions& o, double cell_m) {
  return make(centres, region, o, cell_m, {});
}

DistanceField DistanceField::make(std::span<const Vec3> centres, const Box& region, const DistanceFieldOptions& o,
                                  double cell_m, const std::function<Vec3(const Vec3&)>& free_side) {
  o.validate();
  require(region.valid(), "distance field: the region must be finite with lo < hi");
  DistanceField f;
  f.opt_ = o;
  const Vec3 grow = Vec3::Constant(o.truncation_m);
  f.region_ = {region.lo - grow, region.hi + grow};
  // Grid points on multiples of the cell, so that cell centres of a map on the same lattice fall on them.
  f.origin_ = (f.region_.lo / o.cell_m).array().floor().matrix() * o.cell_m;
  double total = 1;
  for (int a = 0; a < 3; ++a) {
    const double n = std::max(2.0, std::ceil((f.region_.hi[a] - f.origin_[a]) / o.cell_m) + 1);
    require(n < 1e6, "distance field: the region is too large for its cell size");
    f.n_[a] = static_cast<int>(n);
    total *= n;
  }
  if (total > static_cast<double>(o.max_cells))
    throw std::invalid_argument("distance field: the region needs " + std::to_string(static_cast<uint64_t>(total)) +
                                " grid points, more than max_cells " + std::to_string(o.max_cells));
  f.dist_.assign(static_cast<size_t>(total), std::numeric_limits<float>::infinity());
  f.owner_.assign(static_cast<size_t>(total), -1);
  for (const Vec3& c : centres) {
    if (!c.allFinite()) continue;
    const Vec3 u = (c - f.origin_) / o.cell_m;
    const int i = static_cast<int>(std::lround(u.x())), j = static_cast<int>(std::lround(u.y())),
              k = static_cast<int>(std::lround(u.z()));
    if (i < 0 || j < 0 || k < 0 || i >= f.n_[0] || j >= f.n_[1] || k >= f.n_[2]) continue;
    const size_t at = (static_cast<size_t>(k) * f.n_[1] + j) * f.n_[0] + i;
    if (f.owner_[at] >= 0) continue;  // one centre per grid point
    f.dist_[at] = 0;
    f.owner_[at] = static_cast<int32_t>(f.surfels_.size());
    f.surfels_.push_back({c, c, Vec3::Zero()});
  }
  f.transform();
  f.fitNormals(cell_m > 0 && std::isfinite(cell_m) ? cell_m : 0.5, free_side);
  return f;
}

DistanceField DistanceField::build(const KdTree& map, const Box& region, const DistanceFieldOptions& o) {
  o.validate();
  require(region.valid(), "distance field: the region must be finite with lo < hi");
  const Vec3 grow = Vec3::Constant(o.truncation_m);
  const Box query{region.lo - grow, region.hi + grow};
  const double min_cell = map.options().min_cell_size_m;
  std::vector<Vec3> centres;
  map.leavesInBox(query, [&](const Leaf& l) {
    if (l.value <= o.occupied_above) return;
    // A leaf of several minimum cells (conglomerated) gives a lattice of centres, one per cell it holds.
    Idx3 n{};
    Vec3 step;
    const Vec3 s = l.box.size();
    for (int a = 0; a < 3; ++a) {
      n[a] = std::clamp(static_cast<int>(std::floor(s[a] / min_cell)), 1, 4096);
      step[a] = s[a] / n[a];
    }
    for (int k = 0; k < n[2]; ++k)
      for (int j = 0; j < n[1]; ++j)
        for (int i = 0; i < n[0]; ++i) {
          const Vec3 c = l.box.lo + Vec3((i + 0.5) * step.x(), (j + 0.5) * step.y(), (k + 0.5) * step.z());
          if (query.contains(c)) centres.push_back(c);
        }
  });
  // The side the beams came from: the free cells around an occupied one. A wall seen by a horizontal scan
  // is a strip one or two cells tall, whose own plane (through the strip) may be the wrong one.
  const auto free_side = [&](const Vec3& c) {
    Vec3 sum = Vec3::Zero();
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          const Vec3 d(dx, dy, dz);
          const auto leaf = map.leafAt(c + min_cell * d);
          if (leaf && leaf->value < 0) sum += d.normalized();
        }
    return sum;
  };
  return make(centres, region, o, min_cell, free_side);
}

void DistanceField::transform() {
  const int nmax = std::max({n_[0], n_[1], n_[2]});
  std::vector<double> f(nmax), d(nmax), z(nmax + 1);
  std::vector<int32_t> fs(nmax), ds(nmax);
  std::vector<int> v(nmax);
  const size_t sx = 1, sy = static_cast<size_t>(n_[0]), sz = sy * n_[1];
  const auto pass = [&](int axis, size_t stride, int na, int nb, size_t sa, size_t sb) {
    const int n = n_[axis];
    for (int b = 0; b < nb; ++b)
      for (int a = 0; a < na; ++a) {
        const size_t base = a * sa + b * sb;
        for (int q = 0; q < n; ++q) {
          f[q] = dist_[base + q * stride];
          fs[q] = owner_[base + q * stride];
        }
        edt1d(f.data(), fs.data(), d.data(), ds.data(), n, v.data(), z.data());
        for (int q = 0; q < n; ++q) {
          dist_[base + q * stride] = static_cast<float>(d[q]);
          owner_[base + q * stride] = ds[q];
        }
      }
  };
  pass(0, sx, n_[1], n_[2], sy, sz);
  pass(1, sy, n_[0], n_[2], sx, sz);
  pass(2, sz, n_[0], n_[1], sx, sy);
  const float cell = static_cast<float>(opt_.cell_m), trunc = static_cast<float>(opt_.truncation_m);
  for (size_t i = 0; i < dist_.size(); ++i) {
    const float x = dist_[i];
    const float dm = std::isfinite(x) ? std::sqrt(x) * cell : trunc;
    dist_[i] = std::min(dm, trunc);
    if (dm >= trunc) owner_[i] = -1;
  }
}

// A surfel's normal: the plane through the centres within 1.5 cells (the 3 x 3 cells of a wall around this
// one, not the diagonal across a corner) where the smallest spread is under a quarter of the next, if it
// agrees with the side the free cells are on; else that free side where it is clear; else none.
void DistanceField::fitNormals(double cell_m, const std::function<Vec3(const Vec3&)>& free_side) {
  const double r = 2.5 * cell_m, r2 = r * r;
  const auto key = [r](const Vec3& c) {
    const auto k = [r](double v) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v / r)) & 0x1fffff); };
    return k(c.x()) | k(c.y()) << 21 | k(c.z()) << 42;
  };
  std::unordered_multimap<uint64_t, int32_t> grid;
  grid.reserve(surfels_.size());
  for (size_t i = 0; i < surfels_.size(); ++i) grid.emplace(key(surfels_[i].centre), static_cast<int32_t>(i));
  planar_ = 0;
  for (auto& s : surfels_) {
    Vec3 mean = Vec3::Zero();
    Mat3 m2 = Mat3::Zero();
    int n = 0;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const auto range = grid.equal_range(key(s.centre + r * Vec3(dx, dy, dz)));
          for (auto it = range.first; it != range.second; ++it) {
            const Vec3& c = surfels_[it->second].centre;
            if ((c - s.centre).squaredNorm() > r2) continue;
            mean += c;
            m2 += c * c.transpose();
            ++n;
          }
        }
    if (n < 3) continue;
    mean /= n;
    const Eigen::SelfAdjointEigenSolver<Mat3> e(m2 / n - mean * mean.transpose());
    const Vec3 ev = e.eigenvalues();  // ascending
    if (ev(1) < 0.25 * ev(2)) {
      // A line of cells: a wall cut by a horizontal scan (the usual case with the thesis' scanner), or a
      // strip of ground or roof crossed by a tilted one. The cells alone do not say which way it faces;
      // the free cells around do: beams reached it from there. Free cells beside it (or none known): a
      // vertical wall, normal horizontal across the line; free cells above or below: a floor, normal in
      // the vertical plane through the line. Along the line nothing is known; a steep line (a corner, a
      // pole) gives no normal.
      const Vec3 along = e.eigenvectors().col(2);
      const Vec3 across = Vec3(-along.y(), along.x(), 0);
      if (std::abs(along.z()) < 0.5 && across.norm() > 0.5) {
        const Vec3 h = across.normalized();
        const Vec3 open = free_side ? free_side(s.centre) : Vec3::Zero();
        const double on = open.norm();
        if (on == 0 || std::abs(open.z()) <= 0.4 * on)
          s.normal = h;
        else if (std::abs(open.z()) >= 0.8 * on)
          s.normal = along.cross(h).normalized();
      }
    } else if (ev(0) < 0.25 * ev(1)) {
      s.normal = e.eigenvectors().col(0).normalized();
    }
    s.point = mean;
    if (s.normal.squaredNorm() > 0) ++planar_;
  }
}

bool DistanceField::gridIndex(const Vec3& p, size_t& index) const {
  if (dist_.empty()) return false;
  const Vec3 u = (p - origin_) / opt_.cell_m;
  const double i = std::round(u.x()), j = std::round(u.y()), k = std::round(u.z());
  if (!(i >= 0 && j >= 0 && k >= 0 && i < n_[0] && j < n_[1] && k < n_[2])) return false;
  index = (static_cast<size_t>(k) * n_[1] + static_cast<size_t>(j)) * n_[0] + static_cast<size_t>(i);
  return true;
}

const Surfel* DistanceField::nearestSurfel(const Vec3& p) const {
  size_t i = 0;
  if (!gridIndex(p, i) || owner_[i] < 0) return nullptr;
  return &surfels_[static_cast<size_t>(owner_[i])];
}

double DistanceField::nearest(const Vec3& p) const {
  size_t i = 0;
  return gridIndex(p, i) ? dist_[i] : opt_.truncation_m;
}

double DistanceField::at(const Vec3& p, Vec3* grad) const {
  if (grad) grad->setZero();
  if (dist_.empty()) return opt_.truncation_m;
  const Vec3 u = (p - origin_) / opt_.cell_m;
  const double fi = std::floor(u.x()), fj = std::floor(u.y()), fk = std::floor(u.z());
  if (!(fi >= 0 && fj >= 0 && fk >= 0 && fi + 1 < n_[0] && fj + 1 < n_[1] && fk + 1 < n_[2])) return opt_.truncation_m;
  const size_t i = static_cast<size_t>(fi), j = static_cast<size_t>(fj), k = static_cast<size_t>(fk);
  const double x = u.x() - fi, y = u.y() - fj, z = u.z() - fk;
  const size_t sy = n_[0], sz = sy * n_[1];
  const float* c = &dist_[k * sz + j * sy + i];
  const double c000 = c[0], c100 = c[1], c010 = c[sy], c110 = c[sy + 1];
  const double c001 = c[sz], c101 = c[sz + 1], c011 = c[sz + sy], c111 = c[sz + sy + 1];
  const double c00 = c000 + (c100 - c000) * x, c10 = c010 + (c110 - c010) * x;
  const double c01 = c001 + (c101 - c001) * x, c11 = c011 + (c111 - c011) * x;
  const double c0 = c00 + (c10 - c00) * y, c1 = c01 + (c11 - c01) * y;
  if (grad) {
    const double dx0 = (c100 - c000) + ((c110 - c010) - (c100 - c000)) * y;
    const double dx1 = (c101 - c001) + ((c111 - c011) - (c101 - c001)) * y;
    (*grad) = Vec3(dx0 + (dx1 - dx0) * z, (c10 - c00) + ((c11 - c01) - (c10 - c00)) * z, c1 - c0) / opt_.cell_m;
  }
  return c0 + (c1 - c0) * z;
}

// ---- registration ------------------------------------------------------------

FixResult registerPoints(const DistanceField& field, std::span<const Vec3> points, const RegistrationOptions& o,
                         const Vec3& predicted) {
  FixResult r;
  std::vector<Vec3> pts;
  size_t finite_count = 0;
  for (const Vec3& p : points) finite_count += p.allFinite();
  r.rejected_points = points.size() - finite_count;
  const size_t stride = std::max<size_t>(1, (finite_count + o.max_points - 1) / o.max_points);
  pts.reserve(std::min(finite_count, o.max_points));
  size_t seen = 0;
  for (const Vec3& p : points)
    if (p.allFinite() && seen++ % stride == 0) pts.push_back(p);
  r.points = pts.size();
  if (pts.size() < o.min_points) return r;
  if (field.empty() || field.seeds() == 0) {
    r.status = FixStatus::kEmptyMap;
    return r;
  }
  const double c2 = o.inlier_m * o.inlier_m;

  // Where a point lies against the map: its nearest centre (within `reach`) and its distance from that
  // centre's plane (from the centre itself where there is no plane).
  const double reach = 3 * o.inlier_m;
  struct Against {
    const Surfel* sf = nullptr;
    double residual = 0;  // signed, along the normal
    bool planar = false;
  };
  const auto against = [&](const Vec3& q) {
    Against m;
    const Surfel* sf = field.nearestSurfel(q);
    if (!sf) return m;
    const double dist = (q - sf->centre).norm();
    if (dist > reach) return m;
    m.sf = sf;
    m.planar = sf->normal.squaredNorm() > 0;
    m.residual = m.planar ? sf->normal.dot(q - sf->point) : dist;
    return m;
  };

  // Coarse: a truncated quadratic of the residuals, over every offset the drift may have reached.
  struct Coarse {
    Vec3 t;
    double cost;
  };
  std::vector<Coarse> coarse;
  const int nh = static_cast<int>(std::floor(o.max_offset_m / o.coarse_step_m + 1e-9));
  const int nv = static_cast<int>(std::floor(o.max_offset_down_m / o.coarse_step_m + 1e-9));
  coarse.reserve(static_cast<size_t>((2 * nh + 1) * (2 * nh + 1) * (2 * nv + 1)));
  Coarse best{Vec3::Zero(), std::numeric_limits<double>::infinity()};
  for (int a = -nh; a <= nh; ++a)
    for (int b = -nh; b <= nh; ++b)
      for (int c = -nv; c <= nv; ++c) {
        const Vec3 t = predicted + o.coarse_step_m * Vec3(a, b, c);
        double cost = 0;
        for (const Vec3& p : pts) {
          const Against m = against(p + t);
          const double d = m.sf ? std::min(std::abs(m.residual), o.inlier_m) : o.inlier_m;
          cost += d * d;
        }
        // the prior breaks ties towards the prediction (a direction nothing constrains stays where it was)
        cost += 1e-6 * (t - predicted).squaredNorm();
        coarse.push_back({t, cost});
        if (cost < best.cost) best = coarse.back();
      }

  // Gauss-Newton, point to plane, Huber weights, the weak prior pulling towards the prediction. A centre
  // without a plane (an edge, a pole, a lone cell) gives no term: pulling a point to it would lock the fit
  // to the map's lattice along the surface, where nothing is known.
  const double s2 = o.point_sigma_m * o.point_sigma_m;
  const double prior = 1.0 / (o.prior_sigma_m * o.prior_sigma_m);
  Vec3 t = best.t;
  for (r.iterations = 0; r.iterations < o.max_iterations;) {
    ++r.iterations;
    Mat3 h = Mat3::Identity() * prior;
    Vec3 b = (t - predicted) * prior;
    for (const Vec3& p : pts) {
      const Against m = against(p + t);
      if (!m.sf || !m.planar) continue;
      const double ar = std::abs(m.residual);
      const double w = ar <= o.inlier_m ? 1.0 : o.inlier_m / ar;
      h += (w / s2) * m.sf->normal * m.sf->normal.transpose();
      b += (w / s2) * m.residual * m.sf->normal;
    }
    Vec3 step = -h.ldlt().solve(b);
    if (!step.allFinite()) break;
    // The coarse search put the answer within a step of its best; a direction the points barely constrain
    // must not run off with a long step.
    if (step.norm() > 0.5 * o.coarse_step_m) step *= 0.5 * o.coarse_step_m / step.norm();
    const Vec3 before = t;
    t = (t + step)
            .cwiseMax(best.t - Vec3::Constant(o.coarse_step_m))
            .cwiseMin(best.t + Vec3::Constant(o.coarse_step_m));
    if ((t - before).norm() < 1e-4) break;
  }

  // Inliers and the information of the fit.
  Mat3 info = Mat3::Zero();
  double rr = 0, ss = 0;
  size_t planar_terms = 0;
  std::unordered_set<uint64_t> cells;
  for (const Vec3& p : pts) {
    const Against m = against(p + t);
    if (!m.sf || std::abs(m.residual) >= o.inlier_m) continue;
    ++r.inliers;
    ss += m.residual * m.residual;
    if (m.planar) {
      info += m.sf->normal * m.sf->normal.transpose() / s2;
      rr += m.residual * m.residual / s2;
      ++planar_terms;
    }
    const Vec3 q = (p + t) / o.independent_cell_m;
    const auto key = [](double v) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v)) & 0x1fffff); };
    cells.insert(key(q.x()) | key(q.y()) << 21 | key(q.z()) << 42);
  }
  r.inlier_ratio = static_cast<double>(r.inliers) / static_cast<double>(pts.size());
  r.rms_m = r.inliers ? std::sqrt(ss / static_cast<double>(r.inliers)) : 0;
  // The residuals' own spread when it is wider than assumed; end points in one cell share its error.
  const double scale = planar_terms > 3 ? std::max(1.0, rr / static_cast<double>(planar_terms - 3)) : 1.0;
  const double independent = r.inliers ? static_cast<double>(cells.size()) / static_cast<double>(r.inliers) : 0;
  Mat3 data = info * (independent / scale);
  // A horizontal direction is known only if enough separate cells face along it. A handful of tilted
  // normals (the edge of a patch of ground, a kerb) must not pass for a wall: what they claim is dropped,
  // and the offset along that direction stays the prediction.
  {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eh(data.topLeftCorner<2, 2>());
    for (int k = 0; k < 2; ++k) {
      const Vec3 u(eh.eigenvectors()(0, k), eh.eigenvectors()(1, k), 0);
      std::unordered_map<uint64_t, double> facing;  // per cell: how squarely its surface faces along u
      for (const Vec3& p : pts) {
        const Against m = against(p + t);
        if (!m.sf || !m.planar || std::abs(m.residual) >= o.inlier_m) continue;
        const Vec3 q = m.sf->centre / o.independent_cell_m;
        const auto key = [](double v) { return static_cast<uint64_t>(static_cast<int64_t>(std::floor(v)) & 0x1fffff); };
        const double c = m.sf->normal.dot(u);
        double& f = facing[key(q.x()) | key(q.y()) << 21 | key(q.z()) << 42];
        f = std::max(f, c * c);
      }
      double cells_facing = 0;
      for (const auto& [cell, f] : facing) cells_facing += f;
      if (cells_facing >= o.min_facing_cells) continue;
      const Mat3 keep = Mat3::Identity() - u * u.transpose();
      data = keep * data * keep;
      t -= u * u.dot(t - predicted);
    }
  }
  r.offset = t;
  const Mat3 information = data + Mat3::Identity() * prior;
  r.covariance = information.inverse();
  const Eigen::Matrix2d ch = r.covariance.topLeftCorner<2, 2>();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eh(ch);
  r.horizontal_sigma_m = std::sqrt(std::max(0.0, eh.eigenvalues().maxCoeff()));
  if (r.inlier_ratio < o.min_inlier_ratio) {
    r.status = FixStatus::kTooFewInliers;
    return r;
  }
  if (!(r.horizontal_sigma_m <= o.max_sigma_m)) {
    r.status = FixStatus::kDegenerate;
    return r;
  }
  // Another coarse offset far from this one (in the fit's own sigma, and beyond the coarse cell the fit
  // started from) that fits almost as well and is a local minimum of the coarse cost: two places in the
  // map look alike from here.
  const Eigen::Matrix2d ih = ch.inverse();
  const int sa = (2 * nh + 1) * (2 * nv + 1), sb = 2 * nv + 1;  // index strides of a and b in `coarse`
  for (int a = -nh; a <= nh; ++a)
    for (int b = -nh; b <= nh; ++b)
      for (int c = -nv; c <= nv; ++c) {
        const auto at = [&](int i, int j, int k) -> const Coarse& {
          return coarse[static_cast<size_t>((i + nh) * sa + (j + nh) * sb + (k + nv))];
        };
        const Coarse& x = at(a, b, c);
        if (x.cost > o.ambiguity_ratio * best.cost + 1e-9 * c2) continue;  // best: the coarse minimum
        const Eigen::Vector2d d = (x.t - t).head<2>();
        if (d.norm() < 1.5 * o.coarse_step_m || d.dot(ih * d) < 16.0) continue;
        bool minimum = true;
        for (int i = std::max(-nh, a - 1); i <= std::min(nh, a + 1) && minimum; ++i)
          for (int j = std::max(-nh, b - 1); j <= std::min(nh, b + 1) && minimum; ++j)
            for (int k = std::max(-nv, c - 1); k <= std::min(nv, c + 1); ++k)
              if (at(i, j, k).cost < x.cost) {
                minimum = false;
                break;
              }
        if (!minimum) continue;
        r.status = FixStatus::kAmbiguous;
        return r;
      }
  r.status = FixStatus::kOk;
  return r;
}

Vec3 sampleEndPoint(const Pose& body, const Pose& mount, double az, double el, double range) {
  const double ce = std::cos(el);
  const Vec3 beam(ce * std::cos(az), ce * std::sin(az), std::sin(el));
  const Pose sensor = body.compose(mount);
  return sensor.position + sensor.orientation * (beam * range);
}

// ---- the window and the cached field ----------------------------------------

PositionFixer::PositionFixer(const PositionFixerOptions& o) : opt_(o) {
  opt_.validate();
}

void PositionFixer::setReference(std::shared_ptr<const KdTree> map, uint64_t version) {
  map_ = std::move(map);
  version_ = version;
  field_valid_ = false;
  field_ = {};
}

bool PositionFixer::addPoint(int64_t stamp_ns, const Vec3& p) {
  if (!p.allFinite()) return false;
  const int64_t window = static_cast<int64_t>(opt_.window_s * 1e9);
  if (!points_.empty() && stamp_ns < points_.back().stamp_ns - window) return false;
  points_.push_back({stamp_ns, p});
  const int64_t newest = std::max(stamp_ns, points_.back().stamp_ns);
  while (!points_.empty() && points_.front().stamp_ns < newest - window) points_.pop_front();
  return true;
}

std::optional<PositionFixer::Fix> PositionFixer::fix(const Vec3& predicted) {
  if (!map_) return std::nullopt;
  Fix out;
  scratch_.clear();
  Box bb{Vec3::Constant(std::numeric_limits<double>::infinity()),
         Vec3::Constant(-std::numeric_limits<double>::infinity())};
  long double stamps = 0;
  for (const auto& s : points_) {
    scratch_.push_back(s.p);
    bb.lo = bb.lo.cwiseMin(s.p);
    bb.hi = bb.hi.cwiseMax(s.p);
    stamps += static_cast<long double>(s.stamp_ns);
  }
  out.stamp_ns = points_.empty() ? 0 : static_cast<int64_t>(stamps / static_cast<long double>(points_.size()));
  if (scratch_.size() >= opt_.registration.min_points) {
    const auto& ro = opt_.registration;
    const Vec3 need(ro.max_offset_m + ro.inlier_m, ro.max_offset_m + ro.inlier_m, ro.max_offset_down_m + ro.inlier_m);
    const Box needed{bb.lo + predicted - need, bb.hi + predicted + need};
    const Vec3 trunc = Vec3::Constant(opt_.field.truncation_m);
    const bool inside = field_valid_ && (needed.lo.array() >= (field_.region().lo + trunc).array()).all() &&
                        (needed.hi.array() <= (field_.region().hi - trunc).array()).all();
    if (!inside) {
      const Vec3 margin(opt_.field_margin_m, opt_.field_margin_m, std::min(opt_.field_margin_m, 2.0));
      field_ = DistanceField::build(*map_, {needed.lo - margin, needed.hi + margin}, opt_.field);
      field_valid_ = true;
      out.field_rebuilt = true;
      ++builds_;
    }
  }
  out.result = registerPoints(field_, scratch_, opt_.registration, predicted);
  return out;
}

// ---- fusion in the nav source ----------------------------------------------

FixFusion::Corrected FixFusion::correct(int64_t stamp_ns, const Vec3& estimate, double estimate_sigma_m,
                                        bool degraded) {
  const double est_sigma = std::isfinite(estimate_sigma_m) && estimate_sigma_m > 0 ? estimate_sigma_m : 0;
  if (have_last_ && stamp_ns > last_ns_) {
    const double dt = static_cast<double>(stamp_ns - last_ns_) * 1e-9;
    if (degraded) {
      const double qh = opt_.drift_rate_mps * opt_.drift_rate_mps * dt;
      const double qv = opt_.drift_rate_down_mps * opt_.drift_rate_down_mps * dt;
      p_.diagonal() += Vec3(qh, qh, qv);
      raw_var_ += qh;
    } else {
      const double k = std::max(0.0, 1.0 - dt / opt_.release_s);
      x_ *= k;
      p_ *= k * k;
      raw_var_ *= k * k;
    }
  }
  if (!have_last_ || stamp_ns > last_ns_) {
    last_ns_ = stamp_ns;
    have_last_ = true;
    degraded_ = degraded;
  }
  // The estimate's own sigma, with the drift part (as this filter models it) replaced by the correction's.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> e(p_.topLeftCorner<2, 2>());
  const double ph = std::max(0.0, e.eigenvalues().maxCoeff());
  const double white2 = std::max(0.0, est_sigma * est_sigma - raw_var_);
  const double sigma = fused_in_dropout_ ? std::min(est_sigma, std::sqrt(white2 + ph)) : est_sigma;
  if (!degraded) fused_in_dropout_ = fused_in_dropout_ && x_.norm() > 1e-3;
  return {estimate + x_, sigma};
}

FuseResult FixFusion::fuse(int64_t stamp_ns, const Vec3& offset, const Mat3& cov) {
  if (!offset.allFinite() || !finite(cov)) return FuseResult::kBadFix;
  const Mat3 r = 0.5 * (cov + cov.transpose());
  const Eigen::SelfAdjointEigenSolver<Mat3> er(r);
  if (er.eigenvalues().minCoeff() <= 0) return FuseResult::kBadFix;
  // Only the directions the fix knows (sigma within max_fix_sigma_m): along a wall the scene did not
  // constrain, a fix says nothing, and what its prior put there must not pull the estimate.
  const double lim = opt_.max_fix_sigma_m * opt_.max_fix_sigma_m;
  Eigen::Matrix<double, 3, 3> h = Eigen::Matrix<double, 3, 3>::Zero();
  Vec3 rd = Vec3::Zero();
  int k = 0;
  for (int i = 0; i < 3; ++i)
    if (er.eigenvalues()(i) <= lim) {
      h.row(k) = er.eigenvectors().col(i).transpose();
      rd(k) = er.eigenvalues()(i);
      ++k;
    }
  if (k == 0) return FuseResult::kBadFix;
  if (!have_last_ || !degraded_) return FuseResult::kNotDegraded;
  if (stamp_ns < last_ns_ - static_cast<int64_t>(opt_.max_fix_age_s * 1e9)) return FuseResult::kTooOld;
  if (stamp_ns > last_ns_ + static_cast<int64_t>(opt_.max_fix_age_s * 1e9)) return FuseResult::kBadFix;
  const double age = std::max(0.0, static_cast<double>(last_ns_ - stamp_ns) * 1e-9);
  const Vec3 q(opt_.drift_rate_mps * opt_.drift_rate_mps, opt_.drift_rate_mps * opt_.drift_rate_mps,
               opt_.drift_rate_down_mps * opt_.drift_rate_down_mps);
  const Mat3 walk = Mat3(q.asDiagonal()) * age;  // what the drift did since the fix's stamp
  const Eigen::MatrixXd hk = h.topRows(k);
  const Eigen::MatrixXd rk = Eigen::MatrixXd(rd.head(k).asDiagonal()) + hk * walk * hk.transpose();
  const Eigen::VectorXd nu = hk * (offset - x_);  // the fix measures the correction the raw estimate needed
  const Eigen::MatrixXd s = hk * p_ * hk.transpose() + rk;
  const Eigen::LDLT<Eigen::MatrixXd> sl(s);
  if (nu.dot(sl.solve(nu)) > opt_.gate_sigma * opt_.gate_sigma) return FuseResult::kGated;
  const Eigen::MatrixXd gain = p_ * hk.transpose() * sl.solve(Eigen::MatrixXd::Identity(k, k));
  x_ += gain * nu;
  p_ = (Mat3::Identity() - gain * hk) * p_;
  p_ = 0.5 * (p_ + p_.transpose());
  ++fused_;
  fused_in_dropout_ = true;
  return FuseResult::kFused;
}

}  // namespace helimap::core

#include "helimap/replay/accuracy.hpp"

#include "helimap/core/nav_log.hpp"
#include "helimap/core/pipeline.hpp"

#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>
#include <sstream>

namespace helimap::replay {
namespace {

constexpr int kBias = 1 << 20;  // lattice indices in (-2^20, 2^20): +-262 km at 0.25 m

uint64_t key(int x, int y, int z) {
  return (uint64_t(uint32_t(x + kBias)) << 42) | (uint64_t(uint32_t(y + kBias)) << 21) | uint64_t(uint32_t(z + kBias));
}

// Every lattice cell the segment crosses (Amanatides & Woo), into `out`; the
// last one also into `last` when given.
void crossed(const core::Vec3& a, const core::Vec3& b, double res, std::unordered_set<uint64_t>& out,
             std::unordered_set<uint64_t>* last) {
  const core::Vec3 pa = a / res, pb = b / res, d = pb - pa;
  int c[3], step[3];
  double tmax[3], tdelta[3];
  for (int i = 0; i < 3; ++i) {
    c[i] = static_cast<int>(std::floor(pa[i]));
    step[i] = d[i] > 0 ? 1 : (d[i] < 0 ? -1 : 0);
    tdelta[i] = step[i] ? std::abs(1.0 / d[i]) : 1e30;
    tmax[i] = step[i] > 0 ? (c[i] + 1 - pa[i]) / d[i] : step[i] < 0 ? (c[i] - pa[i]) / d[i] : 1e30;
  }
  for (;;) {
    out.insert(key(c[0], c[1], c[2]));
    const int ax = tmax[0] < tmax[1] ? (tmax[0] < tmax[2] ? 0 : 2) : (tmax[1] < tmax[2] ? 1 : 2);
    if (tmax[ax] > 1.0) break;
    c[ax] += step[ax];
    tmax[ax] += tdelta[ax];
  }
  if (last) last->insert(key(c[0], c[1], c[2]));
}

}  // namespace

GroundTruth::GroundTruth(const Capture& cap, const core::World& world, const core::LaserCalibration& cal,
                         double max_range_m, double resolution_m)
    : world_(world), res_(resolution_m) {
  if (cap.truth.empty()) return;
  if (world.timed() && !cap.samples.empty()) world_ = world.at(cap.samples.back().index / cal.sample_rate_hz);
  const core::Pose mount = core::sensorMount(cal);
  const double nav_period_s = cap.truth.size() > 1 ? (cap.truth[1].stamp_ns - cap.truth[0].stamp_ns) * 1e-9 : 1.0;
  for (const auto& s : cap.samples) {
    const double t = s.index / cal.sample_rate_hz;
    const size_t a = std::min(cap.truth.size() - 1, static_cast<size_t>(t / nav_period_s));
    const size_t b = std::min(cap.truth.size() - 1, a + 1);
    const auto body = core::interpolate(
        {cap.truth[a].stamp_ns, cap.truth[a].pose}, {cap.truth[b].stamp_ns, cap.truth[b].pose},
        std::clamp<int64_t>(static_cast<int64_t>(std::llround(t * 1e9)), cap.truth[a].stamp_ns, cap.truth[b].stamp_ns));
    const core::Pose sp = (body ? *body : cap.truth[a].pose).compose(mount);
    const core::Vec3 dir = sp.orientation * core::Vec3(std::cos(s.true_azimuth_rad), std::sin(s.true_azimuth_rad), 0);
    const bool ended = !std::isnan(s.true_range_m);
    crossed(sp.position, sp.position + (ended ? s.true_range_m : max_range_m) * dir, res_, crossed_,
            ended ? &hit_ : nullptr);
  }
}

core::Box GroundTruth::cell(uint64_t k) const {
  const int x = int((k >> 42) & 0x1fffff) - kBias, y = int((k >> 21) & 0x1fffff) - kBias, z = int(k & 0x1fffff) - kBias;
  const core::Vec3 lo = res_ * core::Vec3(x, y, z);
  return {lo, lo + core::Vec3::Constant(res_)};
}

AccuracyScore GroundTruth::score(const OccupancyFn& occupied, std::vector<MarkedCell>* marks) const {
  AccuracyScore s;
  s.crossed = crossed_.size();
  for (uint64_t k : crossed_) {
    const core::Box b = cell(k);
    const bool truth = world_.touches(b);
    const bool pred = occupied(b.center());
    s.tp += truth && pred;
    s.ghosts += !truth && pred;
    s.misses += truth && !pred;
    if (!truth && pred) {
      const core::Vec3 one = core::Vec3::Constant(res_), two = 2 * one;
      if (world_.touches({b.lo - one, b.hi + one}))
        ++s.ghosts_adjacent;
      else if (world_.touches({b.lo - two, b.hi + two}))
        ++s.ghosts_near;
      else
        ++s.ghosts_far;
    }
    if (marks && (truth || pred))
      marks->push_back({b, truth && pred ? CellMark::kFound : (pred ? CellMark::kGhost : CellMark::kMissed)});
  }
  for (uint64_t k : hit_) {
    const core::Box b = cell(k);
    if (!world_.touches(b)) continue;  // an end point on a cell's face towards the beam
    ++s.hit_cells;
    s.hit_found += occupied(b.center());
  }
  s.precision = s.tp + s.ghosts ? double(s.tp) / double(s.tp + s.ghosts) : 0;
  s.recall = s.tp + s.misses ? double(s.tp) / double(s.tp + s.misses) : 0;
  s.f1 = s.precision + s.recall > 0 ? 2 * s.precision * s.recall / (s.precision + s.recall) : 0;
  s.hit_recall = s.hit_cells ? double(s.hit_found) / double(s.hit_cells) : 0;
  return s;
}

OccupancyFn octomapOccupancy(const Capture& cap, const core::LaserCalibration& cal, double resolution_m, size_t* leaves,
                             const std::function<bool(const core::Vec3&)>& inside, double* free_inside_m3) {
  const auto log = core::parseNavLog(cap.nav_csv, "nav");
  core::PoseBuffer poses(log.rows.size() + 1);
  for (const auto& r : log.rows)
    poses.push({static_cast<int64_t>(std::llround(r.t * 1e9)),
                {core::Vec3(r.n, r.e, r.d), core::Quat(core::rotationFromRpy(r.roll, r.pitch, r.yaw))}});
  core::AsciiParser parser;
  core::ScanFilter filter(cal, core::ScanFilterOptions{});
  std::vector<core::RawRecord> raw, rec;
  parser.feed(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(cap.laser.data()), cap.laser.size()), raw);
  parser.finish(raw);
  for (const auto& r : raw) filter.push(r, rec);
  filter.finish(rec);
  const core::Pose mount = core::sensorMount(cal);
  const auto period_ns = static_cast<int64_t>(std::llround(1e9 / cal.sample_rate_hz));
  auto tree = std::make_shared<octomap::OcTree>(resolution_m);
  octomap::KeyRay ray;
  for (const auto& r : rec) {
    if (r.kind == core::RawRecord::Kind::kRejected) continue;
    const auto body = poses.at(static_cast<int64_t>(r.index) * period_ns, 50'000'000, 250'000'000);
    if (!body) continue;
    const core::Pose s = body->compose(mount);
    const double az = cal.angle(r.angle_count);
    const core::Vec3 dir = s.orientation * core::Vec3(std::cos(az), std::sin(az), 0);
    const bool miss = r.kind == core::RawRecord::Kind::kNoReturn || cal.range(r.range_count) >= cal.max_range_m;
    const core::Vec3 e = s.position + (miss ? cal.max_range_m : cal.range(r.range_count)) * dir;
    const octomap::point3d o(float(s.position.x()), float(s.position.y()), float(s.position.z()));
    const octomap::point3d end(float(e.x()), float(e.y()), float(e.z()));
    if (!miss) {
      tree->insertRay(o, end);
    } else if (tree->computeRayKeys(o, end, ray)) {
      for (const auto& k : ray) tree->updateNode(k, false);
    }
  }
  if (leaves) *leaves = tree->getNumLeafNodes();
  if (free_inside_m3 && inside) {
    *free_inside_m3 = 0;
    for (auto it = tree->begin_leafs(); it != tree->end_leafs(); ++it) {
      const auto p = it.getCoordinate();
      if (tree->isNodeOccupied(*it) || !inside(core::Vec3(p.x(), p.y(), p.z()))) continue;
      const double e = it.getSize();
      *free_inside_m3 += e * e * e;
    }
  }
  return [tree](const core::Vec3& p) {
    const octomap::OcTreeNode* n = tree->search(p.x(), p.y(), p.z());
    return n && tree->isNodeOccupied(n);
  };
}

Comparison compare(const Options& base, const Capture& cap, const core::World& world, const core::LaserCalibration& cal,
                   double max_range_m, double res, bool want_marks) {
  Comparison c;
  c.resolution_m = res;
  Options opt = base;
  const double scale = opt.local_map.cell_size_m / res;
  for (int i = 0; i < 3; ++i)
    opt.local_map.dims[i] = std::max(1, static_cast<int>(std::lround(opt.local_map.dims[i] * scale)));
  opt.local_map.cell_size_m = res;
  opt.tree.min_cell_size_m = res;
  const GroundTruth truth(cap, world, cal, max_range_m, res);
  using clock = std::chrono::steady_clock;
  auto t0 = clock::now();
  core::KdTree tree(opt.tree);
  std::istringstream laser(cap.laser);
  c.replay = run(opt, cap.nav_csv, "nav", laser, cal, tree);
  c.helimap_s = std::chrono::duration<double>(clock::now() - t0).count();
  c.helimap_leaves = tree.leafCount();
  c.helimap = truth.score(
      [&](const core::Vec3& p) {
        const auto l = tree.leafAt(p);
        return l && l->value > 0;
      },
      want_marks ? &c.helimap_marks : nullptr);
  // inside a building (the world scored against), above the ground's own cells
  const core::World& at_end = truth.world();
  const auto inside = [&](const core::Vec3& p) { return p.z() < at_end.ground_down - res && at_end.solid(p); };
  tree.forEachLeaf([&](const core::Leaf& l) {
    if (l.value < 0 && inside(l.box.center())) c.helimap_free_inside_m3 += l.box.size().prod();
  });
  t0 = clock::now();
  const auto om = octomapOccupancy(cap, cal, res, &c.octomap_leaves, inside, &c.octomap_free_inside_m3);
  c.octomap_s = std::chrono::duration<double>(clock::now() - t0).count();
  c.octomap = truth.score(om, want_marks ? &c.octomap_marks : nullptr);
  return c;
}

}  // namespace helimap::replay

// Accuracy: a simulated urban mission, replayed and exported, scored against
// the world it came from. The evaluator: a 0.5 m voxel lattice; a cell is truly
// occupied when it touches a building or the ground; precision and recall over
// the cells the true rays crossed. OctoMap gets the same samples (same parsing,
// same interpolated poses) at the same resolution.
#include "helimap/config/core_options.hpp"
#include "helimap/core/nav_log.hpp"
#include "helimap/replay/capture.hpp"
#include "helimap/replay/replay.hpp"

#include <octomap/OcTree.h>

#include <catch2/catch.hpp>

#include <fstream>
#include <iostream>
#include <sstream>
#include <unordered_set>

using namespace helimap;
using namespace helimap::core;

namespace {
constexpr double kRes = 0.5;

uint64_t key(int x, int y, int z) {
  return (uint64_t(uint32_t(x + 100000)) << 42) | (uint64_t(uint32_t(y + 100000)) << 21) |
         uint64_t(uint32_t(z + 100000));
}
Box cellOf(uint64_t k) {
  const int x = int((k >> 42) & 0x1fffff) - 100000, y = int((k >> 21) & 0x1fffff) - 100000,
            z = int(k & 0x1fffff) - 100000;
  const Vec3 lo = kRes * Vec3(x, y, z);
  return {lo, lo + Vec3::Constant(kRes)};
}

// Every lattice cell the segment crosses (Amanatides & Woo), into `out`.
void crossed(const Vec3& a, const Vec3& b, std::unordered_set<uint64_t>& out) {
  const Vec3 pa = a / kRes, pb = b / kRes, d = pb - pa;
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
}

struct Score {
  double precision, recall;
  size_t tp, fp, fn;
};
template <class Pred>
Score score(const std::unordered_set<uint64_t>& cells, const World& w, Pred&& predicted) {
  size_t tp = 0, fp = 0, fn = 0;
  for (uint64_t k : cells) {
    const Box b = cellOf(k);
    const bool truth = w.touches(b);
    const bool pred = predicted(b.center());
    tp += truth && pred;
    fp += !truth && pred;
    fn += truth && !pred;
  }
  return {tp + fp ? double(tp) / double(tp + fp) : 0, tp + fn ? double(tp) / double(tp + fn) : 0, tp, fp, fn};
}
}  // namespace

TEST_CASE("accuracy: a replayed urban mission scores precision >= 0.95 and recall at least OctoMap's at 0.5 m",
          "[accuracy][slow]") {
  const std::string src = HELIMAP_SOURCE_DIR;
  const World world = config::loadWorld(src + "/config/worlds/urban.yaml");
  const auto flight = config::loadFlightPlan(src + "/config/flights/survey-150.yaml");
  RangefinderModel model;
  model.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  const auto cap = replay::simulateCapture(flight.plan, flight.noise, world, model, false);
  const std::string nav = "/tmp/helimap_acc_nav.csv", laser = "/tmp/helimap_acc_laser.txt";
  std::ofstream(nav) << cap.nav_csv;
  std::ofstream(laser, std::ios::binary) << cap.laser;

  // helimap: the replay (driver parsing, per-sample poses, local + global map)
  replay::Options opt;
  opt.tree.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
  opt.tree.min_cell_size_m = kRes;
  KdTree tree(opt.tree);
  const auto sum = replay::run(opt, nav, laser, model.cal, tree);
  REQUIRE(sum.lines == cap.samples.size());

  // OctoMap: the same samples as the replay saw them (same parser, filter, poses)
  const auto log = parseNavLog(cap.nav_csv, "nav");
  PoseBuffer poses(log.rows.size() + 1);
  for (const auto& r : log.rows)
    poses.push({static_cast<int64_t>(std::llround(r.t * 1e9)),
                {Vec3(r.n, r.e, r.d), Quat(rotationFromRpy(r.roll, r.pitch, r.yaw))}});
  AsciiParser parser;
  ScanFilter filter(model.cal, ScanFilterOptions{});
  std::vector<RawRecord> raw, rec;
  parser.feed(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(cap.laser.data()), cap.laser.size()), raw);
  parser.finish(raw);
  for (const auto& r : raw) filter.push(r, rec);
  filter.finish(rec);
  const Pose mount{Vec3(model.cal.mount_offset_m[0], model.cal.mount_offset_m[1], model.cal.mount_offset_m[2]),
                   Quat::Identity()};
  octomap::OcTree om(kRes);
  for (const auto& r : rec) {
    if (r.kind == RawRecord::Kind::kRejected) continue;
    const auto body = poses.at(static_cast<int64_t>(r.index) * 2'000'000, 50'000'000, 250'000'000);
    if (!body) continue;
    const Pose s = body->compose(mount);
    const double az = model.cal.angle(r.angle_count);
    const Vec3 dir = s.orientation * Vec3(std::cos(az), std::sin(az), 0);
    const bool miss = r.kind == RawRecord::Kind::kNoReturn || model.cal.range(r.range_count) >= model.cal.max_range_m;
    const double range = miss ? model.cal.max_range_m : model.cal.range(r.range_count);
    const Vec3 e = s.position + range * dir;
    const octomap::point3d o(float(s.position.x()), float(s.position.y()), float(s.position.z()));
    const octomap::point3d end(float(e.x()), float(e.y()), float(e.z()));
    if (!miss) {
      om.insertRay(o, end);
    } else {
      octomap::KeyRay kr;
      if (om.computeRayKeys(o, end, kr))
        for (const auto& k : kr) om.updateNode(k, false);
    }
  }

  // the cells the true rays crossed
  std::unordered_set<uint64_t> cells;
  const Pose true_mount = mount;
  for (const auto& s : cap.samples) {
    const double t = s.index / model.cal.sample_rate_hz;
    const size_t a = std::min(cap.truth.size() - 1, static_cast<size_t>(t * 100));
    const size_t b = std::min(cap.truth.size() - 1, a + 1);
    const auto body = interpolate(
        {cap.truth[a].stamp_ns, cap.truth[a].pose}, {cap.truth[b].stamp_ns, cap.truth[b].pose},
        std::clamp<int64_t>(static_cast<int64_t>(std::llround(t * 1e9)), cap.truth[a].stamp_ns, cap.truth[b].stamp_ns));
    const Pose sp = body->compose(true_mount);
    const Vec3 dir = sp.orientation * Vec3(std::cos(s.true_azimuth_rad), std::sin(s.true_azimuth_rad), 0);
    const double r = std::isnan(s.true_range_m) ? model.max_range_m : s.true_range_m;
    crossed(sp.position, sp.position + r * dir, cells);
  }
  const Score ours = score(cells, world, [&](const Vec3& c) {
    const auto l = tree.leafAt(c);
    return l && l->value > 0;
  });
  const Score theirs = score(cells, world, [&](const Vec3& c) {
    const octomap::OcTreeNode* n = om.search(c.x(), c.y(), c.z());
    return n && om.isNodeOccupied(n);
  });
  std::cout << "accuracy over " << cells.size() << " crossed cells (" << cap.samples.size() << " samples):\n"
            << "  helimap: precision " << ours.precision << " recall " << ours.recall << " (tp " << ours.tp << ", fp "
            << ours.fp << ", fn " << ours.fn << ")\n"
            << "  octomap: precision " << theirs.precision << " recall " << theirs.recall << " (tp " << theirs.tp
            << ", fp " << theirs.fp << ", fn " << theirs.fn << ")" << std::endl;
  CHECK(ours.precision >= 0.95);
  CHECK(ours.recall >= theirs.recall);
  CHECK(ours.tp > 500);
}

TEST_CASE("replay: a corrupt line, a nav gap, a missing file are reported and never crash it", "[accuracy][replay]") {
  const std::string src = HELIMAP_SOURCE_DIR;
  const World world = config::loadWorld(src + "/config/worlds/urban.yaml");
  const auto flight = config::loadFlightPlan(src + "/config/flights/heli1.yaml");
  RangefinderModel model;
  model.cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  auto cap = replay::simulateCapture(flight.plan, flight.noise, world, model, false);
  // damage: garbage lines in the capture, a 2 s hole and a NaN row in the nav log
  for (size_t at : {cap.laser.size() / 10, cap.laser.size() / 2, cap.laser.size() * 9 / 10})
    cap.laser.replace(at, 5, "Zq#@!");
  std::string nav;
  std::istringstream in(cap.nav_csv);
  size_t line = 0, dropped = 0;
  for (std::string l; std::getline(in, l); ++line) {
    if (line > 1000 && line <= 1200) {
      ++dropped;
      continue;  // t in (10 s, 12 s]: a nav gap
    }
    nav += (line == 2000 ? std::string("20.0,nan,0,0,0,0,0") : l) + "\n";
  }
  const std::string navp = "/tmp/helimap_acc_badnav.csv", laserp = "/tmp/helimap_acc_badlaser.txt";
  std::ofstream(navp) << nav;
  std::ofstream(laserp, std::ios::binary) << cap.laser;
  replay::Options opt;
  KdTree tree(opt.tree);
  const auto s = replay::run(opt, navp, laserp, model.cal, tree);
  CHECK(s.nav_rejected == 1);  // the NaN row, with its line number
  CHECK_THAT(s.nav_errors.at(0),
             Catch::Contains(":1801:"));  // input line 2000, after the 200 dropped rows, plus the header
  CHECK(s.rejected.count("bad_line"));    // the garbage lines
  CHECK(s.no_pose > 400);                 // ~2 s x 500 Hz minus the interpolable edges
  CHECK(s.hits > 1000);
  CHECK_THROWS_WITH(replay::run(opt, "/nonexistent/nav.csv", laserp, model.cal, tree),
                    Catch::Contains("/nonexistent/nav.csv"));
  CHECK_THROWS_WITH(replay::run(opt, navp, "/nonexistent/laser.txt", model.cal, tree), Catch::Contains("laser.txt"));
}

// helimap-bench: figures for the mapping core against OctoMap (Debian's
// liboctomap-dev) on the same generated rays, in one process, single-threaded.
// Prints one JSON line per case. See docs/benchmarks.md.
#include "helimap/config/core_options.hpp"
#include "helimap/core/delta_client.hpp"
#include "helimap/core/kd_tree.hpp"
#include "helimap/core/local_map.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/core/shared_map.hpp"
#include "helimap/replay/capture.hpp"
#include "helimap/replay/replay.hpp"

#include <octomap/OcTree.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace helimap;
using namespace helimap::core;
using Clock = std::chrono::steady_clock;

namespace {

using Ray = core::RaySegment;
struct Batch {
  std::vector<Ray> rays;
  double t_s = 0;  // the batch's time (the local map's clock: end points are confirmed within confirm_s)
};

double seconds(Clock::time_point a) {
  return std::chrono::duration<double>(Clock::now() - a).count();
}

// The thesis' scanner: the three urban flights one after the other, 500 Hz,
// ±80° horizontal sweep, batches of 25 (20 Hz). Rays carry their own origin.
std::vector<Batch> scannerRays(const std::string& src, double max_seconds) {
  const World w = config::loadWorld(src + "/config/worlds/urban.yaml");
  const LaserCalibration cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  std::vector<Batch> out;
  double total = 0;
  for (int v = 1; v <= 3 && total < max_seconds; ++v) {
    const auto f = config::loadFlightPlan(src + "/config/flights/heli" + std::to_string(v) + ".yaml");
    const auto truth = simulateFlight(f.plan, 100);
    RangefinderModel m;
    m.cal = cal;
    m.seed = v;
    RangefinderSim sim(m, w);
    const Pose mount = sim.mountPose();
    const uint64_t n =
        std::min<uint64_t>(static_cast<uint64_t>(truth.size()) * 5, static_cast<uint64_t>((max_seconds - total) * 500));
    Batch b;
    for (uint64_t i = 0; i < n; ++i) {
      const Pose& body = truth[std::min<size_t>(truth.size() - 1, i / 5)].pose;
      const SimSample s = sim.sample(i, body);
      const Pose sensor = body.compose(mount);
      const double az = cal.angle(s.angle_count);
      const Vec3 dir = sensor.orientation * Vec3(std::cos(az), std::sin(az), 0);
      const double r = s.no_return ? cal.max_range_m : cal.range(s.range_count);
      const bool hit = !s.no_return && r < cal.max_range_m;
      b.rays.push_back({sensor.position, sensor.position + std::min(r, cal.max_range_m) * dir, hit});
      if (b.rays.size() == 25) {
        b.t_s = total + i / 500.0;
        out.push_back(std::move(b));
        b = Batch{};
      }
    }
    total += n / 500.0;
  }
  return out;
}

// A dense 3D lidar: 32 beams x 1024 azimuths per scan, along a path.
std::vector<Batch> lidarRays(const std::string& src, int scans) {
  const World w = config::loadWorld(src + "/config/worlds/urban.yaml");
  LidarModel m;
  m.beams = 32;
  m.azimuths = 1024;
  m.max_range_m = 30;
  std::mt19937_64 rng(3);
  std::vector<Batch> out;
  for (int k = 0; k < scans; ++k) {
    Pose p;
    p.position = Vec3(55 - 1.5 * k, -45 + 0.5 * k, -6);
    const auto pts = lidarScan(m, w, p, rng);
    Batch b;
    b.t_s = 0.1 * k;  // 10 scans a second
    for (const auto& q : pts) {
      const Vec3 d(std::cos(q.elevation_rad) * std::cos(q.azimuth_rad),
                   std::cos(q.elevation_rad) * std::sin(q.azimuth_rad), std::sin(q.elevation_rad));
      b.rays.push_back({p.position, p.position + q.range_m * d, !q.no_return});
    }
    out.push_back(std::move(b));
  }
  return out;
}

size_t countRays(const std::vector<Batch>& bs) {
  size_t n = 0;
  for (const auto& b : bs) n += b.rays.size();
  return n;
}

struct LocalResult {
  double s;
  uint64_t visits;
  size_t moves;
};

LocalResult runLocal(const std::vector<Batch>& bs, double res, Traversal t, UpdateRule r, const Idx3& dims, double zoff,
                     ClampedMode mode = ClampedMode::kVisit) {
  LocalMapOptions o;
  o.dims = dims;
  o.cell_size_m = res;
  o.desired_offset_m = Vec3(dims[0] * res / 2, dims[1] * res / 2, zoff);
  o.max_deviation_m = 2 * res;
  o.traversal = t;
  o.rule = r;
  o.clamped.mode = mode;
  LocalMap m(o);
  const auto t0 = Clock::now();
  for (const auto& b : bs) {
    m.follow(b.rays.back().origin);
    m.setTime(b.t_s);
    m.beginBatch();
    m.insertSegments(b.rays);
    m.endBatch();
  }
  return {seconds(t0), m.stats().cell_visits, m.stats().moves};
}

double runOctoRays(const std::vector<Batch>& bs, double res, size_t& memory, size_t& nodes) {
  octomap::OcTree tree(res);
  const auto t0 = Clock::now();
  for (const auto& b : bs)
    for (const auto& ray : b.rays) {
      const octomap::point3d o(float(ray.origin.x()), float(ray.origin.y()), float(ray.origin.z()));
      const octomap::point3d e(float(ray.end.x()), float(ray.end.y()), float(ray.end.z()));
      if (ray.hit) {
        tree.insertRay(o, e);
      } else {
        // a miss: free space to max range, no occupied end point
        octomap::KeyRay kr;
        if (tree.computeRayKeys(o, e, kr))
          for (const auto& k : kr) tree.updateNode(k, false);
      }
    }
  const double s = seconds(t0);
  memory = tree.memoryUsage();
  nodes = tree.size();
  return s;
}

double runOctoCloud(const std::vector<Batch>& bs, double res, size_t& memory, size_t& nodes) {
  octomap::OcTree tree(res);
  const auto t0 = Clock::now();
  for (const auto& b : bs) {
    octomap::Pointcloud pc;
    const Vec3& o = b.rays[b.rays.size() / 2].origin;  // one origin per cloud (OctoMap's API)
    double maxr = 0;
    for (const auto& ray : b.rays) {
      pc.push_back(float(ray.end.x()), float(ray.end.y()), float(ray.end.z()));
      maxr = std::max(maxr, (ray.end - ray.origin).norm());
    }
    tree.insertPointCloud(pc, octomap::point3d(float(o.x()), float(o.y()), float(o.z())), -1, false, false);
  }
  const double s = seconds(t0);
  memory = tree.memoryUsage();
  nodes = tree.size();
  return s;
}

void line(const std::string& json) {
  std::printf("%s\n", json.c_str());
  std::fflush(stdout);
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// --octomap off: the helimap lines only (for profiling with perf); no ratio.
bool g_octomap = true;
std::string g_only;  // "exact/clamped" etc.: run only that local-map variant (profiling)

void caseLocal(const std::string& name, const std::vector<Batch>& bs, const Idx3& dims05, double zoff, int repeat) {
  const size_t n = countRays(bs);
  for (double res : {0.5, 0.25}) {
    const Idx3 dims = res == 0.5 ? dims05 : Idx3{dims05[0] * 2, dims05[1] * 2, dims05[2] * 2};
    size_t om_mem = 0, om_nodes = 0;
    double om = 1e30;
    for (int k = 0; k < repeat && g_octomap; ++k) om = std::min(om, runOctoRays(bs, res, om_mem, om_nodes));
    double oc = 1e30;
    size_t oc_mem = 0, oc_nodes = 0;
    for (int k = 0; k < repeat && g_octomap; ++k) oc = std::min(oc, runOctoCloud(bs, res, oc_mem, oc_nodes));
    if (g_octomap)
      line("{\"case\":\"" + name + "\",\"impl\":\"octomap.insertRay\",\"res_m\":" + num(res) +
           ",\"rays\":" + std::to_string(n) + ",\"s\":" + num(om) + ",\"rays_per_s\":" + num(n / om) + "}");
    if (g_octomap)
      line("{\"case\":\"" + name + "\",\"impl\":\"octomap.insertPointCloud\",\"res_m\":" + num(res) +
           ",\"rays\":" + std::to_string(n) + ",\"s\":" + num(oc) + ",\"rays_per_s\":" + num(n / oc) +
           ",\"note\":\"one origin per batch\"}");
    struct Rule {
      UpdateRule rule;
      ClampedMode mode;
      const char* name;  // clamped: the visit mode (the default); clamped_batch: one update per cell per batch
    };
    for (Traversal t : {Traversal::kExact, Traversal::kBresenham})
      for (const Rule& r : {Rule{UpdateRule::kClamped, ClampedMode::kVisit, "clamped"},
                            Rule{UpdateRule::kClamped, ClampedMode::kBatch, "clamped_batch"},
                            Rule{UpdateRule::kThesis, ClampedMode::kVisit, "thesis"}}) {
        const std::string variant = std::string(t == Traversal::kExact ? "exact" : "bresenham") + "/" + r.name;
        if (!g_only.empty() && g_only != variant) continue;
        LocalResult best{1e30, 0, 0};
        for (int k = 0; k < repeat; ++k) {
          const auto x = runLocal(bs, res, t, r.rule, dims, zoff, r.mode);
          if (x.s < best.s) best = x;
        }
        line("{\"case\":\"" + name + "\",\"impl\":\"helimap.local_map\",\"traversal\":\"" +
             (t == Traversal::kExact ? "exact" : "bresenham") + "\",\"rule\":\"" + r.name + "\",\"res_m\":" + num(res) +
             ",\"dims\":[" + std::to_string(dims[0]) + "," + std::to_string(dims[1]) + "," + std::to_string(dims[2]) +
             "],\"rays\":" + std::to_string(n) + ",\"s\":" + num(best.s) + ",\"rays_per_s\":" + num(n / best.s) +
             ",\"cell_visits_per_s\":" + num(best.visits / best.s) + ",\"moves\":" + std::to_string(best.moves) +
             (g_octomap ? ",\"vs_octomap_insertRay\":" + num(om / best.s) : std::string()) + "}");
      }
  }
}

void caseShift() {
  for (int k : {1, 2, 4, 8}) {
    const Idx3 dims{40 * k, 40 * k, 6 * k};
    LocalMapOptions o;
    o.dims = dims;
    o.cell_size_m = 0.5;
    o.desired_offset_m = Vec3(dims[0] * 0.25, dims[1] * 0.25, dims[2] * 0.25);
    o.max_deviation_m = 0.4;
    LocalMap m(o);
    Vec3 p = o.desired_offset_m;
    m.follow(p);
    const int steps = 200;
    const auto t0 = Clock::now();
    for (int i = 0; i < steps; ++i) {
      p.x() += 0.5;
      m.follow(p);
    }
    const double ring = seconds(t0) / steps;
    // the thesis' shift: copy every cell into a temporary grid and back
    std::vector<int32_t> cells(static_cast<size_t>(dims[0]) * dims[1] * dims[2], 1), tmp(cells.size());
    const auto t1 = Clock::now();
    for (int i = 0; i < 20; ++i) {
      std::fill(tmp.begin(), tmp.end(), 0);
      const size_t slab = size_t(dims[1]) * dims[2];
      std::copy(cells.begin() + static_cast<long>(slab), cells.end(), tmp.begin());
      std::copy(tmp.begin(), tmp.end(), cells.begin());
    }
    const double copy = seconds(t1) / 20;
    line("{\"case\":\"shift\",\"dims\":[" + std::to_string(dims[0]) + "," + std::to_string(dims[1]) + "," +
         std::to_string(dims[2]) + "],\"cells\":" + std::to_string(cells.size()) + ",\"ring_us_per_cell_step\":" +
         num(ring * 1e6) + ",\"ring_us_per_slab_cell\":" + num(ring * 1e6 / (dims[1] * dims[2])) +
         ",\"thesis_copy_us\":" + num(copy * 1e6) + "}");
  }
}

void caseGlobal(const std::vector<Batch>& bs, double res, int32_t set_tolerance) {
  // the local map at `res` feeding the kd-tree like the running system: a
  // conglomerated window every 4 batches plus the evicted cells.
  for (AddMode mode : {AddMode::kSet, AddMode::kAdd}) {
    LocalMapOptions o;
    o.dims = {80, 80, 12};
    o.cell_size_m = res;
    o.desired_offset_m = Vec3(20, 20, 3);
    o.max_deviation_m = 1.0;
    if (mode == AddMode::kAdd) {
      o.rule = UpdateRule::kThesis;
      o.traversal = Traversal::kBresenham;
    }
    KdTreeOptions k;
    k.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
    k.min_cell_size_m = res;
    k.add_mode = mode;
    k.merge_tolerance = mode == AddMode::kAdd ? 3 : set_tolerance;
    k.merge_across_sign = mode == AddMode::kAdd;
    // the flying pipeline (core::VehicleMapper): a window every 4 batches plus the evicted cells
    LocalStageOptions ls;
    ls.local_map = o;
    ls.update_rate = 4;
    ls.snapshot_changed_only = mode == AddMode::kSet;
    GlobalStageOptions gs;
    gs.tree = k;
    VehicleMapper vm(ls, gs);
    std::vector<WorldRay> rays;
    for (size_t i = 0; i < bs.size(); ++i) {
      rays.clear();
      for (const auto& r : bs[i].rays) rays.push_back({r.origin, r.end, r.hit});
      vm.integrateRays(rays, bs[i].rays.back().origin, bs[i].t_s);
    }
    const KdTree& t = vm.tree();
    const double global_s = vm.global().stats().cpu_s;
    const size_t boxes = vm.global().stats().boxes;
    const size_t updates = vm.global().stats().windows;
    size_t om_mem = 0, om_nodes = 0;
    runOctoRays(bs, res, om_mem, om_nodes);
    const size_t n = countRays(bs);
    line(std::string("{\"case\":\"global\",\"mode\":\"") + (mode == AddMode::kSet ? "set (modern)" : "add (thesis)") +
         "\",\"merge_tolerance\":" + std::to_string(k.merge_tolerance) + ",\"res_m\":" + num(res) + ",\"mission_s\":" +
         num(n / 500.0) + ",\"updates\":" + std::to_string(updates) + ",\"boxes_added\":" + std::to_string(boxes) +
         ",\"global_cpu_s\":" + num(global_s) + ",\"nodes\":" + std::to_string(t.nodeCount()) +
         ",\"leaves\":" + std::to_string(t.leafCount()) + ",\"bytes_per_node\":" + num(double(sizeof(KdTree::Node))) +
         ",\"memory_bytes\":" + std::to_string(t.memoryBytes()) + ",\"octomap_nodes\":" + std::to_string(om_nodes) +
         ",\"octomap_memory_bytes\":" + std::to_string(om_mem) +
         ",\"memory_vs_octomap\":" + num(double(t.memoryBytes()) / double(om_mem)) + "}");
  }
}

// The merger's work for one vehicle at the thesis' rates: the vehicle's global
// map is built as in caseGlobal, and every second (the global mapper's
// delta_period_s) its changed leaves are applied to a SharedMap. Reports the
// merger's CPU per second of mission per vehicle, hence how many vehicles one
// merger core keeps up with.
void caseMerger(const std::vector<Batch>& bs, double res) {
  LocalMapOptions o;
  o.dims = {80, 80, 12};
  o.cell_size_m = res;
  o.desired_offset_m = Vec3(20, 20, 3);
  o.max_deviation_m = 1.0;
  KdTreeOptions k;
  k.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
  k.min_cell_size_m = res;
  k.add_mode = AddMode::kSet;
  k.merge_tolerance = 1600;
  k.merge_across_sign = false;
  LocalStageOptions ls;
  ls.local_map = o;
  GlobalStageOptions gs;
  gs.tree = k;
  VehicleMapper vm(ls, gs);
  KdTreeOptions sk = k;
  sk.merge_tolerance = 0;
  sk.merge_across_sign = true;
  SharedMap shared(sk, sk);
  LockArbiter arbiter;
  DeltaClient client({}, 1);
  double merger_s = 0;
  size_t deltas = 0, leaves = 0;
  std::vector<WorldRay> rays;
  std::vector<DeltaLeaf> d;
  int64_t now = 0;
  for (size_t i = 0; i < bs.size(); ++i) {
    rays.clear();
    for (const auto& r : bs[i].rays) rays.push_back({r.origin, r.end, r.hit});
    vm.integrateRays(rays, bs[i].rays.back().origin, bs[i].t_s);
    now += 50'000'000;
    if (i % 20 != 19) continue;  // one delta per second, through the real protocol (no DDS)
    const MapVersion cur{1, vm.tree().version()};
    const auto req = client.tick(now, cur);
    if (!req.request) continue;
    const auto ev = arbiter.request(1, req.request->request_id, req.request->lease_ns, false, 0, now);
    if (ev.empty() || ev[0].kind != LockEvent::Kind::kGranted) continue;
    const auto sent = client.onGrant({GrantStatus::kGranted, ev[0].request_id, ev[0].token}, now, cur);
    if (!sent.delta) continue;
    d.clear();
    vm.tree().changedSince(sent.delta->since_tree, [&](const Leaf& l) { d.push_back({l.box, l.value}); });
    const auto t0 = Clock::now();
    const auto ack =
        applyDelta(arbiter, shared,
                   {1, sent.delta->seq, sent.delta->token, sent.delta->base_version, sent.delta->version, d}, now);
    shared.conglomerate();
    merger_s += seconds(t0);
    const auto rel = client.onAck({sent.delta->seq, ack.result, ack.applied_version}, now);
    if (rel.release) arbiter.release(1, rel.release->token, now);
    ++deltas;
    leaves += d.size();
  }
  const double mission = countRays(bs) / 500.0;
  const double per_vehicle = merger_s / mission;  // merger CPU seconds per mission second
  line("{\"case\":\"merger\",\"res_m\":" + num(res) + ",\"mission_s\":" + num(mission) +
       ",\"deltas\":" + std::to_string(deltas) + ",\"leaves\":" + std::to_string(leaves) +
       ",\"leaves_per_s_per_vehicle\":" + num(leaves / mission) + ",\"merger_cpu_s\":" + num(merger_s) +
       ",\"merger_cpu_fraction_per_vehicle\":" + num(per_vehicle) + ",\"vehicles_per_merger_core\":" +
       num(1.0 / per_vehicle) + ",\"apply_leaves_per_s\":" + num(leaves / merger_s) + "}");
}

// The offline replay against OctoMap on the same samples: a simulated capture of
// config/flights/survey-150.yaml over the urban block (as helimap-sim-capture writes it:
// the nav log and the PIC ASCII stream), replayed whole (parsing, the plausibility
// filter, '!' recovery, per-sample poses, the local map, the global map with
// conglomeration: helimap-replay's defaults), against OctoMap's insertRay alone on
// the same samples' rays at 0.5 m.
void caseReplay(const std::string& src, int repeat) {
  const World w = config::loadWorld(src + "/config/worlds/urban.yaml");
  const LaserCalibration cal = config::loadCalibration(src + "/config/laser_calib.yaml");
  const auto f = config::loadFlightPlan(src + "/config/flights/survey-150.yaml");
  RangefinderModel m;
  m.cal = cal;
  const auto cap = replay::simulateCapture(f.plan, f.noise, w, m, false);
  const Pose mount = RangefinderSim(m, w).mountPose();
  Batch rays;
  for (const auto& s : cap.samples) {
    const Pose& body = cap.truth[std::min<size_t>(cap.truth.size() - 1, s.index / 5)].pose;
    const Pose sensor = body.compose(mount);
    const double az = cal.angle(s.angle_count);
    const Vec3 dir = sensor.orientation * Vec3(std::cos(az), std::sin(az), 0);
    const double r = s.no_return ? cal.max_range_m : cal.range(s.range_count);
    rays.rays.push_back(
        {sensor.position, sensor.position + std::min(r, cal.max_range_m) * dir, !s.no_return && r < cal.max_range_m});
  }
  const std::vector<Batch> bs{rays};
  double best = 1e30, om = 1e30;
  replay::Summary sum;
  size_t om_mem = 0, om_nodes = 0;
  for (int k = 0; k < repeat; ++k) {
    replay::Options opt;
    KdTree tree(opt.tree);
    std::istringstream laser(cap.laser);
    const auto t0 = Clock::now();
    sum = replay::run(opt, cap.nav_csv, "nav.csv", laser, cal, tree);
    best = std::min(best, seconds(t0));
    if (g_octomap) om = std::min(om, runOctoRays(bs, 0.5, om_mem, om_nodes));
  }
  line("{\"case\":\"replay\",\"flight\":\"config/flights/survey-150.yaml\",\"samples\":" +
       std::to_string(cap.samples.size()) + ",\"lines\":" + std::to_string(sum.lines) +
       ",\"helimap_replay_s\":" + num(best) + ",\"leaves\":" + std::to_string(sum.leaves) +
       (g_octomap ? ",\"octomap_insertRay_s\":" + num(om) + ",\"replay_over_octomap\":" + num(best / om)
                  : std::string()) +
       "}");
}

}  // namespace

int main(int argc, char** argv) {
  std::string which = "all";
  std::string src = HELIMAP_SOURCE_DIR;
  double mission_s = 150;
  int repeat = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout
          << "usage: helimap-bench [--case all|scan|lidar|shift|global|merger|replay] [--mission-s S] [--repeat N] "
             "[--source DIR] [--octomap on|off] [--walk-lanes 8|4|1|-1]\n"
             "                     [--only TRAVERSAL/RULE]\n\n"
             "Runs the mapping core and OctoMap (liboctomap) on the same generated rays, single-threaded,\n"
             "and prints one JSON line per case:\n"
             "  scan    the thesis' scanner (500 Hz, ±80°) on the three urban flights, S seconds of samples:\n"
             "          local-map insertion (exact/bresenham x clamped/thesis) vs OctoMap insertRay and\n"
             "          insertPointCloud, at 0.5 m and 0.25 m\n"
             "  lidar   a dense 3D lidar (32 x 1024 per scan, 20 scans), same comparison\n"
             "  shift   cost of a one-cell move as the grid grows (ring buffer vs the thesis' copy)\n"
             "  global  the global map over the mission: CPU of all kd-tree work, nodes and memory vs\n"
             "          OctoMap's tree of the same rays at the same resolution\n"
             "  merger  the merger's CPU for one vehicle's deltas (1 per second) at the thesis' rates,\n"
             "          and how many such vehicles one merger core keeps up with\n"
             "  replay  the whole offline replay (parse, filter, poses, local and global map) of a simulated\n"
             "          capture of config/flights/survey-150.yaml vs OctoMap insertRay on its rays, 0.5 m\n"
             "Each timed figure is the best of N runs (default 3). --octomap off skips OctoMap in scan and\n"
             "lidar (helimap's lines only, for profiling; no ratio is printed). --walk-lanes steps the exact\n"
             "walk's rays 8 (AVX-512), 4 (AVX2) or 1 at a time, or -1: in one pass, one ray at a time (the\n"
             "default is the most this processor has; the maps are the same). --only runs one local-map\n"
             "variant (exact or bresenham / clamped, clamped_batch or thesis), e.g. to profile it.\n";
      return 0;
    } else if (a == "--case" && i + 1 < argc) {
      which = argv[++i];
    } else if (a == "--mission-s" && i + 1 < argc) {
      mission_s = std::atof(argv[++i]);
    } else if (a == "--repeat" && i + 1 < argc) {
      repeat = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--octomap" && i + 1 < argc) {
      const std::string v = argv[++i];
      if (v != "on" && v != "off") {
        std::cerr << "helimap-bench: --octomap takes on or off, got '" << v << "'\n";
        return 2;
      }
      g_octomap = v == "on";
    } else if (a == "--walk-lanes" && i + 1 < argc) {
      const std::string v = argv[++i];
      if (v != "8" && v != "4" && v != "1" && v != "-1") {
        std::cerr << "helimap-bench: --walk-lanes takes 8, 4, 1 or -1, got '" << v << "'\n";
        return 2;
      }
      LocalMap::forceWalkLanes(std::stoi(v));
    } else if (a == "--only" && i + 1 < argc) {
      g_only = argv[++i];
      const std::string v = g_only;
      if (v != "exact/clamped" && v != "exact/clamped_batch" && v != "exact/thesis" && v != "bresenham/clamped" &&
          v != "bresenham/clamped_batch" && v != "bresenham/thesis") {
        std::cerr << "helimap-bench: --only takes exact|bresenham / clamped|clamped_batch|thesis, got '" << v << "'\n";
        return 2;
      }
    } else if (a == "--source" && i + 1 < argc) {
      src = argv[++i];
    } else {
      std::cerr << "helimap-bench: unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  std::printf("{\"command\":\"");
  for (int i = 0; i < argc; ++i) std::printf("%s%s", i ? " " : "", argv[i]);
  std::printf("\",\"walk_lanes\":%d}\n", LocalMap::walkLanes());
  try {
    if (which == "all" || which == "scan") {
      const auto bs = scannerRays(src, mission_s);
      caseLocal("scan", bs, {80, 80, 12}, 3.0, repeat);
    }
    if (which == "all" || which == "lidar") {
      const auto bs = lidarRays(src, 20);
      caseLocal("lidar", bs, {160, 160, 40}, 10.0, repeat);
    }
    if (which == "all" || which == "shift") caseShift();
    if (which == "all" || which == "merger") {
      const auto bs = scannerRays(src, mission_s);
      caseMerger(bs, 0.5);
    }
    if (which == "all" || which == "global") {
      const auto bs = scannerRays(src, mission_s);
      for (int32_t tol : {0, 405, 1600}) caseGlobal(bs, 0.5, tol);
    }
    if (which == "all" || which == "replay") caseReplay(src, repeat);
  } catch (const std::exception& e) {
    std::cerr << "helimap-bench: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

#include "helimap/config/core_options.hpp"

#include "helimap/config/yaml_checked.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace helimap::config {

namespace {
std::array<double, 3> arr(const core::Vec3& v) {
  return {v.x(), v.y(), v.z()};
}
core::Vec3 vec(const std::array<double, 3>& a) {
  return {a[0], a[1], a[2]};
}
}  // namespace

void describe(Schema& s, core::LocalMapOptions& o) {
  std::array<double, 3> dims{double(o.dims[0]), double(o.dims[1]), double(o.dims[2])};
  s.field("dims", dims, "cells along x (north), y (east), z (down)", {1, 4096});
  for (int i = 0; i < 3; ++i) {
    if (dims[i] != std::floor(dims[i])) throw ConfigError("local map: dims must be integers");
    o.dims[i] = static_cast<int>(dims[i]);
  }
  s.field("cell_size_m", o.cell_size_m, "cube edge (thesis: 4 ft)", {1e-3, 100});
  auto off = arr(o.desired_offset_m);
  s.field("desired_offset_m", off, "desired sensor position from the grid's min corner (thesis x/y/z_desired_offset)");
  o.desired_offset_m = vec(off);
  s.field("max_deviation_m", o.max_deviation_m, "move when the sensor strays this far (thesis §6.3)", {0, 1000});
  s.choice("traversal", o.traversal, "ray traversal",
           {{"exact", core::Traversal::kExact}, {"bresenham", core::Traversal::kBresenham}});
  s.choice("update_rule", o.rule, "cell update rule",
           {{"clamped", core::UpdateRule::kClamped}, {"thesis", core::UpdateRule::kThesis}});
  int hp = o.hit_points, mp = o.miss_points;
  s.field("hit_points", hp, "thesis rule: added on a hit", {-32768, 32767});
  s.field("miss_points", mp, "thesis rule: added on a miss", {-32768, 32767});
  o.hit_points = hp;
  o.miss_points = mp;
  s.section("clamped", [&](Schema& c) {
    int h = o.clamped.hit, m = o.clamped.miss, lo = o.clamped.min, hi = o.clamped.max;
    c.field("hit", h, "milli-log-odds added on a hit (OctoMap prob_hit 0.7)", {1, 32767});
    c.field("miss", m, "milli-log-odds added on a miss (prob_miss 0.4)", {-32768, -1});
    c.field("min", lo, "lower clamp (clamping_thres_min 0.12)", {-32768, -1});
    c.field("max", hi, "upper clamp (clamping_thres_max 0.97)", {1, 32767});
    double pt = o.clamped.pass_through_m;
    c.field("pass_through_m", pt,
            "a pass leaving the cell more than this before its own end goes on: it clears a batch's hit (batch), "
            "counts a whole miss (visit); negative: no pass goes on",
            {-1, 1e3});
    double eu = o.clamped.end_uncertainty_m;
    c.field("end_uncertainty_m", eu,
            "a pass leaving the cell less than this before its own end (the surface just behind) also beats a lone "
            "hit (0: never)",
            {0, 100});
    c.choice("mode", o.clamped.mode,
             "batch = one update per cell per batch, an end point beats passes ending near it; visit = every visit "
             "counts, passes weighted by where their beam ended, end points confirmed (docs/accuracy.md)",
             {{"batch", core::ClampedMode::kBatch}, {"visit", core::ClampedMode::kVisit}});
    c.field("near_weight", o.clamped.near_weight,
            "visit: share of a miss a pass ending near counts (between end_uncertainty_m and pass_through_m beyond "
            "the cell)",
            {0, 1});
    c.field("behind_weight", o.clamped.behind_weight,
            "visit: share of a miss a pass ending within end_uncertainty_m behind the cell counts", {0, 4});
    c.field("confirm_s", o.clamped.confirm_s,
            "visit: an end point counts once a second one lands in its cell or a neighbour within this time, or it "
            "lands next to an obstacle (0: every end point at once)",
            {0, 3600});
    c.field("miss_stops_at_obstacle", o.clamped.miss_stops_at_obstacle,
            "visit, exact traversal: a ray without a return clears up to the first occupied cell it meets (which "
            "counts the miss), not through it");
    o.clamped.hit = h;
    o.clamped.miss = m;
    o.clamped.min = lo;
    o.clamped.max = hi;
    o.clamped.pass_through_m = pt;
    o.clamped.end_uncertainty_m = eu;
  });
  s.field("lattice_aligned", o.lattice_aligned, "grid corners on multiples of cell_size_m (false: thesis origin)");
  s.field("thesis_compat", o.thesis_compat, "reproduce appendix C's start cell and clipping exactly (bresenham only)");
}

void describePoseUncertainty(Schema& s, core::PoseUncertainty& rule, double& max_sigma_m) {
  s.choice("pose_uncertainty", rule,
           "what a DEGRADED or uncertain nav pose does to its samples (INVALID: never integrated): weight = scaled "
           "by min(1, (cell / 2 sigma)^2), skip_degraded = not integrated, ignore = full weight (the thesis)",
           {{"weight", core::PoseUncertainty::kWeight},
            {"skip_degraded", core::PoseUncertainty::kSkipDegraded},
            {"ignore", core::PoseUncertainty::kIgnore}});
  s.field("max_position_sigma_m", max_sigma_m, "weight: samples on a pose less certain than this are not integrated",
          {0.001, 1e4});
}

void describe(Schema& s, core::SensorLimits& o) {
  s.field("min_range_m", o.min_range_m, "ranges below are rejected", {0, 1e4});
  s.field("max_range_m", o.max_range_m, "ranges at or beyond are misses carving free space to here", {0, 1e4});
  s.field("min_azimuth_rad", o.min_azimuth_rad, "field of view", {-7, 7});
  s.field("max_azimuth_rad", o.max_azimuth_rad, "field of view", {-7, 7});
  s.field("min_elevation_rad", o.min_elevation_rad, "field of view", {-2, 2});
  s.field("max_elevation_rad", o.max_elevation_rad, "field of view", {-2, 2});
}

void describe(Schema& s, core::KdTreeOptions& o) {
  auto lo = arr(o.initial_box.lo), hi = arr(o.initial_box.hi);
  s.field("initial_box_lo_m", lo, "initial root box, min corner (NED)");
  s.field("initial_box_hi_m", hi, "initial root box, max corner (NED)");
  o.initial_box = {vec(lo), vec(hi)};
  s.field("min_cell_size_m", o.min_cell_size_m, "no split below twice this (thesis: 5 ft)", {1e-3, 1e4});
  int tol = o.merge_tolerance, init = o.init_value;
  s.field("merge_tolerance", tol, "conglomerate siblings differing by at most this (0: exact)", {0, 1e9});
  s.field("init_value", init, "value of unexplored space", {-1e9, 1e9});
  o.merge_tolerance = tol;
  o.init_value = init;
  s.choice("add_mode", o.add_mode, "how local cells enter the tree",
           {{"set", core::AddMode::kSet}, {"add", core::AddMode::kAdd}});
  s.choice("parent_value", o.parent_value, "what parents store",
           {{"mean", core::ParentValue::kMean}, {"max", core::ParentValue::kMax}});
  s.choice("split_policy", o.split_policy, "which axis to split",
           {{"longest_axis", core::SplitPolicy::kLongestAxis}, {"flat_z", core::SplitPolicy::kFlatZ}});
  s.field("flat_z_weight", o.flat_z_weight, "flat_z: z competes as if this many times longer", {1, 1000});
  s.field("grow", o.grow, "grow the root for data outside it");
  s.field("merge_across_sign", o.merge_across_sign, "conglomerate occupied with free siblings (the thesis' rule)");
  s.choice("cover_test", o.cover_test, "same-size test of a box against a cell (thesis_x1: C.14 as printed)",
           {{"all_axes", core::CoverTest::kAllAxes}, {"thesis_x1", core::CoverTest::kThesisX1}});
  s.choice("split_children", o.split_children, "what a split leaf's children start with (init_value: C.13)",
           {{"inherit", core::SplitChildren::kInherit}, {"init_value", core::SplitChildren::kInitValue}});
  s.choice("outside", o.outside, "a box the root cannot hold (mark_border: the thesis' recursion)",
           {{"reject", core::OutsideBoxes::kReject}, {"mark_border", core::OutsideBoxes::kMarkBorder}});
}

void describe(Schema& s, core::ScanFilterOptions& o) {
  s.field("max_angle_step_counts", o.max_angle_step_counts, "largest plausible angle change per sample slot", {1, 255});
  s.field("range_spike_counts", o.range_spike_counts, "isolated range jumps beyond this are spikes", {1, 65535});
  s.field("reject_spikes", o.reject_spikes, "reject isolated range spikes");
  s.field("max_pending", o.max_pending, "'!' records held back for their right neighbour (latency bound)", {1, 100000});
  s.field("reject_dropouts", o.reject_dropouts,
          "reject a short run of no-returns between two returns from one surface (a dropout on it, not open space)");
  s.field("max_dropout_run", o.max_dropout_run, "reject_dropouts: the longest run of no-returns so taken", {0, 100});
  s.field("dropout_range_counts", o.dropout_range_counts,
          "reject_dropouts: the neighbours' ranges agree within this many counts", {0, 65535});
}

void describe(Schema& s, core::NavNoise& o) {
  s.field("position_sigma_m", o.position_sigma_m, "white noise on the position estimate", {0, 100});
  s.field("attitude_sigma_rad", o.attitude_sigma_rad, "white noise on roll/pitch/yaw", {0, 1});
  s.field("drift_rate_mps", o.drift_rate_mps, "random-walk drift during GPS dropouts", {0, 100});
  s.field("seed", o.seed, "random seed");
}

void describe(Schema& s, core::PositionFixerOptions& o) {
  s.field("window_s", o.window_s, "register the end points of this last time (two passes of the sweep)", {0.01, 60});
  s.field("field_margin_m", o.field_margin_m, "the distance field reaches this far beyond the window's need",
          {0, 1000});
  s.section("field", [&](Schema& f) {
    f.field("cell_m", o.field.cell_m, "distance field grid spacing", {0.01, 10});
    f.field("truncation_m", o.field.truncation_m, "distances beyond this read as this", {0.01, 100});
    f.field("occupied_above", o.field.occupied_above, "a reference leaf is occupied above this value", {-1e9, 1e9});
    f.field("max_cells", o.field.max_cells, "refuse a field needing more grid points", {8, 1e9});
  });
  s.section("registration", [&](Schema& r) {
    auto& g = o.registration;
    r.field("max_offset_m", g.max_offset_m, "horizontal search radius around the prediction", {0, 100});
    r.field("max_offset_down_m", g.max_offset_down_m, "vertical search radius", {0, 100});
    r.field("coarse_step_m", g.coarse_step_m, "coarse search step", {0.05, 10});
    r.field("inlier_m", g.inlier_m, "an end point this close to the map's surface fits", {0.01, 10});
    r.field("min_inlier_ratio", g.min_inlier_ratio, "fewer fitting end points: too_few_inliers", {0, 1});
    r.field("min_points", g.min_points, "fewer end points: too_few_points", {4, 1e7});
    r.field("max_points", g.max_points, "more are subsampled evenly", {4, 1e7});
    r.field("max_iterations", g.max_iterations, "Gauss-Newton iterations", {1, 1000});
    r.field("prior_sigma_m", g.prior_sigma_m, "the weak prior on the offset (a direction not seen keeps it)",
            {0.01, 1000});
    r.field("point_sigma_m", g.point_sigma_m, "an end point's distance from its cell's plane, one sigma", {0.001, 10});
    r.field("independent_cell_m", g.independent_cell_m, "end points in one cell this big count as one", {0.01, 100});
    r.field("min_facing_cells", g.min_facing_cells, "a horizontal direction is known when this many cells face it",
            {0, 1e6});
    r.field("max_sigma_m", g.max_sigma_m, "degenerate when a horizontal sigma exceeds this", {0.001, 100});
    r.field("ambiguity_ratio", g.ambiguity_ratio,
            "ambiguous when a far local minimum costs less than this times the best", {1, 100});
  });
}

void describe(Schema& s, core::FixFusionOptions& o) {
  s.field("drift_rate_mps", o.drift_rate_mps, "the raw estimate's horizontal random walk while degraded (m/sqrt s)",
          {1e-6, 100});
  s.field("drift_rate_down_mps", o.drift_rate_down_mps, "vertical", {1e-6, 100});
  s.field("gate_sigma", o.gate_sigma, "refuse a fix further than this (Mahalanobis) from the prediction", {0.1, 1000});
  s.field("release_s", o.release_s, "GPS back: the correction fades out with this time constant", {0.01, 3600});
  s.field("max_fix_age_s", o.max_fix_age_s, "refuse a fix older than this", {0.01, 3600});
  s.field("max_fix_sigma_m", o.max_fix_sigma_m, "directions of a fix less certain than this are not fused",
          {0.001, 100});
}

core::LaserCalibration loadCalibration(const std::string& path, std::vector<std::string>* warnings) {
  core::LaserCalibration c;
  loadFile(
      path,
      [&](Schema& s) {
        s.field("angle0_rad", c.angle0_rad, "angle of count 0 (about body z, + starboard)");
        s.field("angle_res_rad", c.angle_res_rad, "rad per angle count");
        s.field("angle_counts", c.angle_counts, "number of angle counts", {2, 65536});
        s.field("min_range_m", c.min_range_m, "range of count 0", {0, 1e4});
        s.field("range_res_m", c.range_res_m, "m per range count", {1e-6, 100});
        s.field("max_count", c.max_count, "largest valid range count", {1, 65535});
        s.field("max_range_m", c.max_range_m, "beyond: no return", {0, 1e5});
        s.field("sample_rate_hz", c.sample_rate_hz, "samples per second", {1, 1e7});
        s.field("sweep_rate_hz", c.sweep_rate_hz, "sweeps per second", {1e-3, 1e4});
        s.field("samples_per_sweep", c.samples_per_sweep, "samples in one sweep (one direction)", {2, 1e7});
        s.field("sweep_pattern", c.sweep_pattern, "triangle");
        s.field("sweep_min_count", c.sweep_min_count, "angle count at one end of the sweep (-1: 0)", {-1, 65535});
        s.field("sweep_max_count", c.sweep_max_count, "angle count at the other end (-1: angle_counts - 1)",
                {-1, 65535});
        s.field("mount_tilt_down_rad", c.mount_tilt_down_rad, "beam tilt below the body x-y plane", {-1.6, 1.6});
        s.field("mount_offset_m", c.mount_offset_m, "sensor offset on the body (FRD)");
        s.field("mount_rpy_rad", c.mount_rpy_rad, "sensor rotation on the body");
        s.ignore("generated");
        s.ignoreIf([](const std::string& k) { return k.size() > 4 && k.compare(k.size() - 4, 4, "_deg") == 0; });
      },
      warnings);
  try {
    c.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(path + ": key '" + e.what());
  }
  return c;
}

namespace {
YAML::Node loadYaml(const std::string& path) {
  YAML::Node n = loadYamlFile(path);
  if (!n.IsMap()) throw ConfigError(path + ": expected a YAML map at the top level");
  return n;
}

std::string str(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n.IsScalar()) throw ConfigError(file + ": key '" + key + "': expected a string");
  return n.Scalar();
}

bool flag(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n.IsScalar()) throw ConfigError(file + ": key '" + key + "': expected true or false");
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file + ": key '" + key + "': expected true or false, got '" + n.Scalar() + "'");
  }
}

double num(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n || !n.IsScalar()) throw ConfigError(file + ": key '" + key + "': expected a number");
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) throw ConfigError(file + ": key '" + key + "': expected a finite number");
    return v;
  } catch (const YAML::Exception&) {
    throw ConfigError(file + ": key '" + key + "': expected a number, got '" + n.Scalar() + "'");
  }
}

std::vector<double> nums(const YAML::Node& n, const std::string& file, const std::string& key, size_t count) {
  if (!n || !n.IsSequence() || n.size() != count)
    throw ConfigError(file + ": key '" + key + "': expected a list of " + std::to_string(count) + " numbers");
  std::vector<double> v;
  for (size_t i = 0; i < count; ++i) v.push_back(num(n[i], file, key + "[" + std::to_string(i) + "]"));
  return v;
}

void onlyKeys(const YAML::Node& n, const std::string& file, const std::string& where,
              std::initializer_list<const char*> keys) {
  for (const auto& kv : n) {
    const std::string k = kv.first.Scalar();  // parseYaml: every key is a scalar
    bool ok = false;
    for (const char* a : keys) ok |= (k == a);
    if (!ok) {
      std::string list;
      for (const char* a : keys) list += (list.empty() ? "" : ", ") + std::string(a);
      throw ConfigError(file + ": key '" + where + k + "': unknown key (expected one of: " + list + ")");
    }
  }
}
}  // namespace

core::World loadWorld(const std::string& path) {
  const YAML::Node root = loadYaml(path);
  onlyKeys(root, path, "", {"ground", "buildings", "seed", "area", "name", "description"});
  core::World w;
  if (root["ground"]) {
    if (!root["ground"].IsMap()) throw ConfigError(path + ": key 'ground': expected a map {down: N}");
    w.ground_down = num(root["ground"]["down"], path, "ground.down");
  }
  const YAML::Node bs = root["buildings"];
  if (bs && !bs.IsSequence()) throw ConfigError(path + ": key 'buildings': expected a list");
  if (bs) {
    for (size_t i = 0; i < bs.size(); ++i) {
      const std::string at = "buildings[" + std::to_string(i) + "].";
      const YAML::Node b = bs[i];
      if (!b.IsMap()) throw ConfigError(path + ": key '" + at.substr(0, at.size() - 1) + "': expected a map");
      onlyKeys(b, path, at, {"name", "center", "size", "yaw_deg", "kind", "courtyard", "base_m", "present_s"});
      core::Building x;
      x.name = b["name"] ? str(b["name"], path, at + "name") : "building_" + std::to_string(i);
      const auto c = nums(b["center"], path, at + "center", 2);
      const auto s = nums(b["size"], path, at + "size", 3);
      x.center_n = c[0];
      x.center_e = c[1];
      x.length = s[0];
      x.width = s[1];
      x.height = s[2];
      if (!(x.length > 0 && x.width > 0 && x.height > 0))
        throw ConfigError(path + ": key '" + at + "size': expected positive length, width, height");
      x.yaw_rad = b["yaw_deg"] ? num(b["yaw_deg"], path, at + "yaw_deg") * M_PI / 180.0 : 0.0;
      if (b["base_m"]) {
        x.base = num(b["base_m"], path, at + "base_m");
        if (!(x.base >= 0)) throw ConfigError(path + ": key '" + at + "base_m': expected >= 0 (metres above ground)");
      }
      if (b["present_s"]) {
        const auto p = nums(b["present_s"], path, at + "present_s", 2);
        x.present_from_s = p[0];
        x.present_until_s = p[1];
        if (!(p[0] < p[1]))
          throw ConfigError(path + ": key '" + at + "present_s': expected [from, until] with from < until (s)");
      }
      w.buildings.push_back(x);
    }
  }
  return w;
}

FlightFile loadFlightPlan(const std::string& path) {
  const YAML::Node root = loadYaml(path);
  onlyKeys(root, path, "",
           {"start", "start_yaw_deg", "max_accel_mps2", "max_yaw_rate_dps", "steps", "nav_noise", "name"});
  FlightFile f;
  auto& p = f.plan;
  const auto st = nums(root["start"], path, "start", 3);
  p.start = {st[0], st[1], st[2]};
  if (root["start_yaw_deg"]) p.start_yaw_rad = num(root["start_yaw_deg"], path, "start_yaw_deg") * M_PI / 180;
  if (root["max_accel_mps2"]) p.max_accel_mps2 = num(root["max_accel_mps2"], path, "max_accel_mps2");
  if (root["max_yaw_rate_dps"])
    p.max_yaw_rate_rps = num(root["max_yaw_rate_dps"], path, "max_yaw_rate_dps") * M_PI / 180;
  const YAML::Node steps = root["steps"];
  if (!steps || !steps.IsSequence() || steps.size() == 0)
    throw ConfigError(path + ": key 'steps': expected a non-empty list");
  for (size_t i = 0; i < steps.size(); ++i) {
    const std::string at = "steps[" + std::to_string(i) + "].";
    const YAML::Node s = steps[i];
    if (!s.IsMap() || s.size() != 1)
      throw ConfigError(path + ": key '" + at.substr(0, at.size() - 1) +
                        "': expected one of {takeoff: ...}, {waypoint: ...}, {hover: ...}, {orbit: ...}, {land: ...}");
    const std::string kind = s.begin()->first.Scalar();
    const YAML::Node a = s.begin()->second;
    core::FlightStep fs;
    const std::string k = at + kind + ".";
    if (kind != "land" && !a.IsMap())
      throw ConfigError(path + ": key '" + at + kind + "': expected a map of its settings");
    if (kind == "takeoff") {
      onlyKeys(a, path, k, {"altitude_m", "speed_mps"});
      fs.kind = core::FlightStep::Kind::kTakeoff;
      fs.target = {0, 0, p.start.z() - num(a["altitude_m"], path, k + "altitude_m")};
      fs.speed_mps = a["speed_mps"] ? num(a["speed_mps"], path, k + "speed_mps") : 2.0;
    } else if (kind == "waypoint") {
      onlyKeys(a, path, k, {"ned", "speed_mps"});
      fs.kind = core::FlightStep::Kind::kWaypoint;
      const auto v = nums(a["ned"], path, k + "ned", 3);
      fs.target = {v[0], v[1], v[2]};
      fs.speed_mps = a["speed_mps"] ? num(a["speed_mps"], path, k + "speed_mps") : 5.0;
    } else if (kind == "hover") {
      onlyKeys(a, path, k, {"duration_s"});
      fs.kind = core::FlightStep::Kind::kHover;
      fs.duration_s = num(a["duration_s"], path, k + "duration_s");
    } else if (kind == "orbit") {
      onlyKeys(a, path, k, {"center", "radius_m", "speed_mps", "turns", "clockwise"});
      fs.kind = core::FlightStep::Kind::kOrbit;
      const auto c = nums(a["center"], path, k + "center", 2);
      fs.center = {c[0], c[1], 0};
      fs.radius_m = num(a["radius_m"], path, k + "radius_m");
      fs.speed_mps = a["speed_mps"] ? num(a["speed_mps"], path, k + "speed_mps") : 4.0;
      fs.turns = a["turns"] ? num(a["turns"], path, k + "turns") : 1.0;
      fs.clockwise = a["clockwise"] ? flag(a["clockwise"], path, k + "clockwise") : true;
    } else if (kind == "land") {
      if (a && a.IsMap()) onlyKeys(a, path, k, {"speed_mps"});
      fs.kind = core::FlightStep::Kind::kLand;
      fs.speed_mps = (a && a.IsMap() && a["speed_mps"]) ? num(a["speed_mps"], path, k + "speed_mps") : 1.5;
    } else {
      throw ConfigError(path + ": key '" + at + kind +
                        "': unknown step (expected takeoff, waypoint, hover, orbit, land)");
    }
    p.steps.push_back(fs);
  }
  if (const YAML::Node nn = root["nav_noise"]) {
    if (!nn.IsMap()) throw ConfigError(path + ": key 'nav_noise': expected a map");
    onlyKeys(nn, path, "nav_noise.",
             {"position_sigma_m", "attitude_sigma_rad", "drift_rate_mps", "seed", "gps_dropouts"});
    if (nn["position_sigma_m"])
      f.noise.position_sigma_m = num(nn["position_sigma_m"], path, "nav_noise.position_sigma_m");
    if (nn["attitude_sigma_rad"])
      f.noise.attitude_sigma_rad = num(nn["attitude_sigma_rad"], path, "nav_noise.attitude_sigma_rad");
    if (nn["drift_rate_mps"]) f.noise.drift_rate_mps = num(nn["drift_rate_mps"], path, "nav_noise.drift_rate_mps");
    if (nn["seed"]) {
      const double seed = num(nn["seed"], path, "nav_noise.seed");
      if (!(seed >= 0 && seed <= 9007199254740992.0 && seed == std::floor(seed)))
        throw ConfigError(path + ": key 'nav_noise.seed': expected an integer in [0, 2^53]");
      f.noise.seed = static_cast<uint64_t>(seed);
    }
    if (const YAML::Node d = nn["gps_dropouts"]) {
      if (!d.IsSequence())
        throw ConfigError(path + ": key 'nav_noise.gps_dropouts': expected a list of [start_s, duration_s]");
      for (size_t i = 0; i < d.size(); ++i) {
        const auto v = nums(d[i], path, "nav_noise.gps_dropouts[" + std::to_string(i) + "]", 2);
        f.noise.gps_dropouts.push_back({v[0], v[1]});
      }
    }
  }
  try {
    p.validate();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(path + ": " + e.what());
  }
  return f;
}

}  // namespace helimap::config

#include "helimap/replay/thesis.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace helimap::replay {
namespace {

using core::Box;
using core::FlightStep;
using core::Vec3;

using core::stepEnds;

int cls(int32_t v) {
  return (v > 0) - (v < 0);
}

// Horizontal distance from p to the building's footprint (0 inside it).
double footprintDistance(const core::Building& b, const Vec3& p) {
  const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
  const double dx = p.x() - b.center_n, dy = p.y() - b.center_e;
  const double u = std::max(0.0, std::abs(c * dx + s * dy) - b.length / 2);
  const double v = std::max(0.0, std::abs(-s * dx + c * dy) - b.width / 2);
  return std::hypot(u, v);
}

// Buildings with an occupied box within `near` m of their footprint (at any height).
std::vector<std::string> seen(const core::World& w, const std::vector<Box>& occupied, double near) {
  std::vector<std::string> out;
  for (const auto& b : w.buildings) {
    const bool any = std::any_of(occupied.begin(), occupied.end(),
                                 [&](const Box& o) { return footprintDistance(b, o.center()) <= near; });
    if (any) out.push_back(b.name);
  }
  return out;
}

std::vector<Box> occupiedLocal(const core::WindowFrame& f) {
  std::vector<Box> out;
  for (int i = 0; i < f.dims[0]; ++i)
    for (int j = 0; j < f.dims[1]; ++j)
      for (int k = 0; k < f.dims[2]; ++k) {
        const int32_t v = f.cells[(static_cast<size_t>(i) * f.dims[1] + j) * f.dims[2] + k];
        if (v <= 0) continue;
        const Vec3 lo = f.origin + Vec3(i, j, k) * f.cell_size_m;
        out.push_back(Box{lo, lo + Vec3::Constant(f.cell_size_m)});
      }
  return out;
}

void describeMoment(ThesisFigure& f, const core::VehicleMapper& mapper, const core::World& world) {
  f.global = std::make_shared<core::KdTree>(mapper.tree());
  const auto& lm = mapper.local().map();
  f.local = core::captureWindow(lm, 1, static_cast<int64_t>(f.t_s * 1e9));
  f.sensor = lm.origin() + lm.sensorOffset();
  lm.forEachKnown([&](const core::Idx3&, int32_t v) {
    ++f.local_known;
    f.local_occupied += v > 0;
  });
  f.local_z_lo = lm.origin().z();
  f.local_z_hi = lm.origin().z() + lm.options().dims[2] * lm.options().cell_size_m;
  std::vector<Box> gocc;
  f.global_occupied_z_lo = std::numeric_limits<double>::infinity();
  f.global_occupied_z_hi = -std::numeric_limits<double>::infinity();
  f.global->forEachLeaf([&](const core::Leaf& l) {
    if (l.value <= 0) return;
    gocc.push_back(l.box);
    f.global_occupied_z_lo = std::min(f.global_occupied_z_lo, l.box.center().z());
    f.global_occupied_z_hi = std::max(f.global_occupied_z_hi, l.box.center().z());
  });
  f.global_occupied = gocc.size();
  if (gocc.empty()) f.global_occupied_z_lo = f.global_occupied_z_hi = 0;
  f.local_sees = seen(world, occupiedLocal(f.local), 1.5);
  f.global_sees = seen(world, gocc, 1.5);
  std::vector<Box> below;  // NED: below is the larger z, and not the ground's own cells (within 1 m of it)
  for (const auto& b : gocc)
    if (b.lo.z() >= f.local_z_hi && b.hi.z() <= world.ground_down - 1.0 + 1e-9) below.push_back(b);
  f.global_sees_below = seen(world, below, 1.5);
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s.empty() ? "-" : s;
}

}  // namespace

Vec3 ThesisScene::flightCentre() const {
  Vec3 lo = flight.start, hi = flight.start;
  for (const auto& e : stepEnds(flight)) {
    lo = lo.cwiseMin(e);
    hi = hi.cwiseMax(e);
  }
  for (const auto& s : flight.steps)
    if (s.kind == FlightStep::Kind::kOrbit) {
      lo = lo.cwiseMin(Vec3(s.center.x() - s.radius_m, s.center.y() - s.radius_m, lo.z()));
      hi = hi.cwiseMax(Vec3(s.center.x() + s.radius_m, s.center.y() + s.radius_m, hi.z()));
    }
  return 0.5 * (lo + hi);
}

ThesisTableRow runThesisTableRow(const std::string& name, const SimulatedMission& m, const ThesisScene& scene) {
  ThesisTableRow r;
  r.name = name;
  r.sum = simulateMission(
      m, scene.world, scene.flight,
      [&](const SimulatedStep& s) {
        r.max_nodes = std::max(r.max_nodes, s.mapper.tree().nodeCount());
        if (r.t_s.empty() || s.t_s >= r.t_s.back() + 1.0) {
          r.t_s.push_back(s.t_s);
          r.nodes_over_time.push_back(static_cast<double>(s.mapper.tree().nodeCount()));
          r.global_cpu_over_time.push_back(s.mapper.global().stats().cpu_s);
        }
      },
      [&](const SimulatedStep& s) { r.tree = std::make_shared<core::KdTree>(s.mapper.tree()); });
  r.leaves = r.tree->leafCount();
  r.nodes = r.tree->nodeCount();
  r.bytes = r.tree->memoryBytes();
  r.tree->forEachLeaf([&](const core::Leaf& l) { r.occupied_leaves += l.value > 0; });
  return r;
}

std::string formatThesisTable(const std::vector<ThesisTableRow>& rows) {
  std::string s =
      "| run | leaves (occupied) | nodes at the end / most | the thesis' total_cells | kd-tree memory | the same at "
      "the thesis' 44 B a node | global updates | global-map CPU: total, per update mean / max | local-map CPU |\n"
      "|---|---|---|---|---|---|---|---|---|\n"
      "| thesis §8.2.2 (its text) | \"nearly 1000 cells\" | | | \"50 MB\" (1000 x 50 B is 50 kB) | ~50 kB | 1 Hz "
      "(\"little or no effect\") | \"time-consuming\" | |\n";
  char b[1024];
  for (const auto& r : rows) {
    std::snprintf(b, sizeof b,
                  "| %s | %zu (%zu) | %zu / %zu | %zu | %.1f kB | %.1f kB | %llu in %.0f s | %.2f s, %.2f / %.1f ms | "
                  "%.2f s |\n",
                  r.name.c_str(), r.leaves, r.occupied_leaves, r.nodes, r.max_nodes, r.nodes / 2, r.bytes / 1024.0,
                  r.nodes * 44 / 1024.0, static_cast<unsigned long long>(r.sum.windows), r.sum.mission_s,
                  r.sum.global_cpu_s, r.sum.windows ? 1e3 * r.sum.global_cpu_s / r.sum.windows : 0.0,
                  r.sum.max_window_ms, r.sum.local_cpu_s);
    s += b;
  }
  return s;
}

ClassAgreement compareClasses(const core::KdTree& a, const core::KdTree& b, const Box& region, double step) {
  ClassAgreement g;
  auto at = [](const core::KdTree& t, const Vec3& p) {
    const auto l = t.leafAt(p);
    return l ? cls(l->value) : 0;
  };
  for (double x = region.lo.x() + step / 2; x < region.hi.x(); x += step)
    for (double y = region.lo.y() + step / 2; y < region.hi.y(); y += step)
      for (double z = region.lo.z() + step / 2; z < region.hi.z(); z += step) {
        const Vec3 p(x, y, z);
        const int ca = at(a, p), cb = at(b, p);
        if (ca == 0 && cb == 0) continue;
        ++g.cells;
        g.same += ca == cb;
        g.occupied_a += ca > 0;
        g.occupied_both += ca > 0 && cb > 0;
      }
  return g;
}

std::vector<ThesisFigure> runThesisFigures(const SimulatedMission& m, const ThesisScene& scene) {
  using K = FlightStep::Kind;
  const std::vector<K> shape{K::kTakeoff, K::kHover,    K::kWaypoint, K::kWaypoint, K::kWaypoint, K::kWaypoint,
                             K::kHover,   K::kWaypoint, K::kWaypoint, K::kOrbit,    K::kWaypoint, K::kLand};
  bool ok = scene.flight.steps.size() == shape.size();
  for (size_t i = 0; ok && i < shape.size(); ++i) ok = scene.flight.steps[i].kind == shape[i];
  if (!ok)
    throw std::invalid_argument(
        "the thesis' figures follow config/flights/thesis-example.yaml's steps (takeoff, hover, 3 waypoints, waypoint "
        "+ hover, 2 waypoints, orbit, waypoint, land); this flight has another shape");
  const auto ends = stepEnds(scene.flight);
  struct Moment {
    const char* id;
    const char* caption;
    int step;        // -1: after one sweep; -2: the end of the mission
    double after_s;  // after arriving
  };
  const std::vector<Moment> moments{
      {"8-5",
       "initial states of the local and global maps, right after the navigation code starts: one sweep's worth of "
       "samples in both",
       -1, 0},
      {"8-6",
       "after take-off, hovering at 30 ft in front of the first building: the local map holds only the "
       "helicopter's height (3 z-cells), the global map the whole history, so the entire wall",
       0, 4},
      {"8-7", "moved around to the right (east) of the building", 3, 0},
      {"8-8", "flying between the two buildings, past the wing of the second", 4, 0},
      {"8-9", "in the courtyard between the buildings: the structure is evident in both maps", 5, 2},
      {"8-10", "finished circling the first building", 9, 0},
      {"8-11", "landed: no obstacles in the local map (nothing detected, the earlier ones shifted off it)", -2, 0},
  };
  std::vector<ThesisFigure> out;
  size_t next = 0;
  // progress through the plan: a step is done when its end is reached, in order (a hover at once; a step
  // ending where the one before ended, as an orbit does, once the flight has been away from it)
  std::vector<double> done_at(ends.size(), -1);
  size_t step = 0;
  bool away = false;
  const double sweep_s = m.laser.cal.samples_per_sweep / m.laser.cal.sample_rate_hz;
  ThesisFigure last;
  auto atEnd = [&](const SimulatedStep& s) {
    last.id = moments.back().id;
    last.caption = moments.back().caption;
    last.t_s = s.t_s;
    describeMoment(last, s.mapper, scene.world);
  };
  simulateMission(
      m, scene.world, scene.flight,
      [&](const SimulatedStep& s) {
        while (step < ends.size()) {
          const bool hover = scene.flight.steps[step].kind == FlightStep::Kind::kHover;
          const bool same_place = step > 0 && (ends[step] - ends[step - 1]).norm() < 2;
          const double d = (s.body.position - ends[step]).norm();
          if (d > 2) away = true;
          if (!(hover || (d < 0.3 && (!same_place || away)))) break;
          done_at[step++] = s.t_s;
          away = false;
        }
        if (next >= moments.size()) return;
        const Moment& mo = moments[next];
        bool take = false;
        if (mo.step == -1)
          take = s.t_s >= sweep_s;
        else if (mo.step >= 0)
          take =
              done_at[static_cast<size_t>(mo.step)] >= 0 && s.t_s >= done_at[static_cast<size_t>(mo.step)] + mo.after_s;
        if (!take) return;
        ThesisFigure f;
        f.id = mo.id;
        f.caption = mo.caption;
        f.t_s = s.t_s;
        describeMoment(f, s.mapper, scene.world);
        out.push_back(std::move(f));
        ++next;
      },
      atEnd);
  // 8-11: the end of the mission
  if (next + 1 != moments.size())
    throw std::runtime_error("the flight did not reach figure " + std::string(moments[next].id) + "'s moment");
  out.push_back(std::move(last));
  return out;
}

std::string formatThesisFigures(const std::vector<ThesisFigure>& figs) {
  std::string s =
      "| figure | the thesis | t (s) | sensor (NED m) | local map: known / occupied cells, z extent | occupied near | "
      "global map: occupied leaves, their heights | occupied near | of them below the local window |\n"
      "|---|---|---|---|---|---|---|---|---|\n";
  char b[2048];
  for (const auto& f : figs) {
    std::snprintf(
        b, sizeof b,
        "| %s | %s | %.1f | (%.1f, %.1f, %.1f) | %zu / %zu, %.1f..%.1f m | %s | %zu, %.1f..%.1f m | %s | %s |\n",
        f.id.c_str(), f.caption.c_str(), f.t_s, f.sensor.x(), f.sensor.y(), f.sensor.z(), f.local_known,
        f.local_occupied, f.local_z_lo, f.local_z_hi, join(f.local_sees).c_str(), f.global_occupied,
        f.global_occupied_z_lo, f.global_occupied_z_hi, join(f.global_sees).c_str(), join(f.global_sees_below).c_str());
    s += b;
  }
  return s;
}

Figure83 runFigure83(const SimulatedMission& m_in, const ThesisScene& scene, double sigma_m, Figure83Errors errors) {
  // the moment of Figure 8-6 (hovering in front of the first building), with range errors of sigma_m
  const auto ends = stepEnds(scene.flight);
  if (scene.flight.steps.size() < 2 || scene.flight.steps[0].kind != FlightStep::Kind::kTakeoff)
    throw std::invalid_argument("Figure 8-3 needs a flight that takes off first");
  auto at = [&](double sigma, Figure83& f) {
    SimulatedMission m = m_in;
    if (errors == Figure83Errors::kRange) {
      m.laser.range_sigma_m = sigma;
    } else if (sigma > 0) {
      core::NavNoise n;
      n.position_sigma_m = sigma;
      n.attitude_sigma_rad = 0;
      n.drift_rate_mps = 0;
      n.seed = 83;
      m.nav_noise = n;
    }
    double arrived = -1;
    bool done = false;
    simulateMission(m, scene.world, scene.flight, [&](const SimulatedStep& s) {
      if (done) return;
      if (arrived < 0 && (s.body.position - ends[0]).norm() < 0.3) arrived = s.t_s;
      if (arrived < 0 || s.t_s < arrived + 6) return;
      f.t_s = s.t_s;
      f.global = std::make_shared<core::KdTree>(s.mapper.tree());
      f.local = core::captureWindow(s.mapper.local().map(), 1, static_cast<int64_t>(s.t_s * 1e9));
      done = true;
    });
    if (!done) throw std::runtime_error("the flight never hovered after take-off");
  };
  Figure83 f;
  f.errors = errors;
  f.sigma_m = sigma_m;
  at(sigma_m, f);
  Figure83 exact;
  at(0.0, exact);
  // the wall: the face of the nearest building that looks at the hover point
  const Vec3 hover = ends[0];
  double best = std::numeric_limits<double>::infinity();
  const core::Building* wall = nullptr;
  for (const auto& b : scene.world.buildings) {
    const double d = footprintDistance(b, hover);
    if (d < best) {
      best = d;
      wall = &b;
    }
  }
  if (!wall) throw std::invalid_argument("Figure 8-3 needs a building");
  f.building = wall->name;
  const double c = std::cos(wall->yaw_rad), s = std::sin(wall->yaw_rad);
  // the four faces: outward normal and half extent along the face
  struct Face {
    Vec3 n, t;
    double off, half;
  };
  const std::vector<Face> faces{{Vec3(c, s, 0), Vec3(-s, c, 0), wall->length / 2, wall->width / 2},
                                {Vec3(-c, -s, 0), Vec3(-s, c, 0), wall->length / 2, wall->width / 2},
                                {Vec3(-s, c, 0), Vec3(c, s, 0), wall->width / 2, wall->length / 2},
                                {Vec3(s, -c, 0), Vec3(c, s, 0), wall->width / 2, wall->length / 2}};
  const Vec3 centre(wall->center_n, wall->center_e, hover.z());
  const Face* face = &faces[0];
  for (const auto& fc : faces)
    if ((hover - centre).dot(fc.n) - fc.off > (hover - centre).dot(face->n) - face->off) face = &fc;
  const Vec3 face_mid = centre + face->off * face->n;
  const double z_band = 1.5 * m_in.local.local_map.cell_size_m;
  auto offsetsOf = [&](const std::vector<Box>& occupied) {
    std::vector<double> out;
    for (const auto& b : occupied) {
      const Vec3 p = b.center();
      if (std::abs(p.z() - hover.z()) > z_band) continue;
      const Vec3 d = p - face_mid;
      if (std::abs(d.dot(face->t)) > face->half) continue;
      const double o = d.dot(face->n);
      if (o < -5 || o > 20) continue;  // this wall's, not another building's
      out.push_back(o);
    }
    std::sort(out.begin(), out.end());
    return out;
  };
  auto offsets = [&](const core::KdTree& t) {
    std::vector<Box> occ;
    t.forEachLeaf([&](const core::Leaf& l) {
      if (l.value > 0) occ.push_back(l.box);
    });
    return offsetsOf(occ);
  };
  auto coverage = [&](const core::KdTree& t) {
    int n = 0, hit = 0;
    for (double u = -face->half + 0.25; u < face->half; u += 0.5) {
      ++n;
      const Vec3 p = face_mid + u * face->t;
      if (t.clearance(p, 1.5).has_value()) ++hit;
    }
    return n ? double(hit) / n : 0.0;
  };
  auto band = [](const std::vector<double>& o) {
    return o.size() < 2 ? 0.0
                        : o[static_cast<size_t>(0.95 * (o.size() - 1))] - o[static_cast<size_t>(0.05 * (o.size() - 1))];
  };
  f.occupied_offsets_m = offsets(*f.global);
  f.smear_m = band(f.occupied_offsets_m);
  const auto ex = offsets(*exact.global);
  f.occupied_exact = ex.size();
  f.smear_exact_m = band(ex);
  const auto lo = offsetsOf(occupiedLocal(f.local)), lx = offsetsOf(occupiedLocal(exact.local));
  f.local_cells = lo.size();
  f.local_smear_m = band(lo);
  f.local_cells_exact = lx.size();
  f.local_smear_exact_m = band(lx);
  f.wall_coverage = coverage(*f.global);
  f.wall_coverage_exact = coverage(*exact.global);
  return f;
}

std::string formatFigure83(const Figure83& f) {
  char b[1024];
  std::snprintf(b, sizeof b,
                "Figure 8-3 (%s errors sigma %.2f m = %.0f ft, hovering in front of %s at t = %.1f s): %zu occupied "
                "global-map cells at the helicopter's height in front of the wall, spread over %.1f m (5th-95th "
                "percentile of their distance from the wall's face; without errors: %zu cells over %.1f m); "
                "%.0f %% of the wall's width has an occupied cell within 1.5 m (%.0f %% without errors); in the "
                "local map: %zu occupied cells over %.1f m (without errors: %zu over %.1f m)\n",
                f.errors == Figure83Errors::kRange ? "range" : "nav position", f.sigma_m, f.sigma_m / 0.3048,
                f.building.c_str(), f.t_s, f.occupied_offsets_m.size(), f.smear_m, f.occupied_exact, f.smear_exact_m,
                100 * f.wall_coverage, 100 * f.wall_coverage_exact, f.local_cells, f.local_smear_m, f.local_cells_exact,
                f.local_smear_exact_m);
  return b;
}

}  // namespace helimap::replay

// The `helimap` Python module (docs/python.md). A thin binding: every answer
// comes from the pure core (core::answer, core::planPath, the vehicle
// pipeline) and the saved-map reader (io::loadAnyMap), as helimap-mapctl
// gives it. Bad input raises ValueError naming what was wrong.
#include "helimap/core/kd_tree.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/map_query.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/planner.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
using namespace helimap;
using core::Vec3;

namespace {

Vec3 vec(const std::vector<double>& v, const char* what) {
  if (v.size() != 3) throw py::value_error(std::string(what) + " must have 3 coordinates (north, east, down)");
  return {v[0], v[1], v[2]};
}
py::tuple tuple3(const Vec3& v) {
  return py::make_tuple(v.x(), v.y(), v.z());
}

class Map {
 public:
  explicit Map(core::KdTree t) : tree_(std::move(t)) {}

  core::QueryAnswer ask(core::QueryRequest r) const {
    const core::QueryAnswer a = core::answer(tree_, r);
    if (a.error != core::QueryError::kOk) throw py::value_error(a.error_text);
    return a;
  }
  py::object at(const std::vector<double>& p) const {
    core::QueryRequest r;
    r.kind = core::QueryKind::kPoint;
    r.point = vec(p, "the point");
    const auto a = ask(r);
    if (!a.found) return py::none();
    py::dict d;
    d["value"] = a.value;
    d["lo"] = tuple3(a.cell.lo);
    d["hi"] = tuple3(a.cell.hi);
    return std::move(d);
  }
  py::dict box(const std::vector<double>& lo, const std::vector<double>& hi) const {
    core::QueryRequest r;
    r.kind = core::QueryKind::kBox;
    r.point = vec(lo, "lo");
    r.point2 = vec(hi, "hi");
    const auto a = ask(r);
    py::dict d;
    d["occupied"] = a.occupied;
    d["free"] = a.free;
    d["unknown"] = a.unknown;
    d["occupied_volume_m3"] = a.occupied_volume_m3;
    return d;
  }
  py::object ray(const std::vector<double>& origin, const std::vector<double>& direction, double max_range) const {
    core::QueryRequest r;
    r.kind = core::QueryKind::kRay;
    r.point = vec(origin, "the origin");
    r.point2 = vec(direction, "the direction");
    r.range_m = max_range;
    const auto a = ask(r);
    if (!a.found) return py::none();
    return py::float_(a.distance_m);
  }
  py::object clearance(const std::vector<double>& p, double radius) const {
    core::QueryRequest r;
    r.kind = core::QueryKind::kClearance;
    r.point = vec(p, "the point");
    r.range_m = radius;
    const auto a = ask(r);
    if (!a.found) return py::none();
    return py::float_(a.distance_m);
  }
  py::object plan(const std::vector<double>& start, const std::vector<double>& goal, double clearance,
                  bool unknown_is_free) const {
    core::QueryRequest r;
    r.kind = core::QueryKind::kPath;
    r.point = vec(start, "the start");
    r.point2 = vec(goal, "the goal");
    r.clearance_m = clearance;
    r.unknown_is_free = unknown_is_free;
    const auto a = ask(r);
    if (!a.found) return py::none();
    py::array_t<double> out({static_cast<py::ssize_t>(a.path.size()), py::ssize_t(3)});
    auto w = out.mutable_unchecked<2>();
    for (size_t i = 0; i < a.path.size(); ++i)
      for (int k = 0; k < 3; ++k) w(static_cast<py::ssize_t>(i), k) = a.path[i][k];
    return std::move(out);
  }
  // leaves as numpy arrays: lo (N, 3), hi (N, 3), value (N,)
  py::tuple leaves(bool include_free, int32_t threshold) const {
    std::vector<core::Leaf> ls;
    tree_.forEachLeaf([&](const core::Leaf& l) {
      if (l.value > threshold || (include_free && l.value < 0)) ls.push_back(l);
    });
    const auto n = static_cast<py::ssize_t>(ls.size());
    py::array_t<double> lo({n, py::ssize_t(3)}), hi({n, py::ssize_t(3)});
    py::array_t<int32_t> v(n);
    auto l = lo.mutable_unchecked<2>();
    auto h = hi.mutable_unchecked<2>();
    auto val = v.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) {
        l(i, k) = ls[static_cast<size_t>(i)].box.lo[k];
        h(i, k) = ls[static_cast<size_t>(i)].box.hi[k];
      }
      val(i) = ls[static_cast<size_t>(i)].value;
    }
    return py::make_tuple(lo, hi, v);
  }
  void save(const std::string& path) const {
    io::atomicWriteFile(path, core::encodeMap(tree_, "written by the helimap Python module"));
  }
  [[nodiscard]] const core::KdTree& tree() const { return tree_; }

 private:
  core::KdTree tree_;
};

Map load(const std::string& path) {
  try {
    return Map(io::loadAnyMap(path));
  } catch (const std::exception& e) {
    throw py::value_error(e.what());
  }
}

// Rows of an (N, 3) float array as Vec3s, checked.
std::vector<Vec3> rows(const py::array_t<double, py::array::c_style | py::array::forcecast>& a, const char* what) {
  if (a.ndim() != 2 || a.shape(1) != 3) throw py::value_error(std::string(what) + " must be an (N, 3) array");
  std::vector<Vec3> out(static_cast<size_t>(a.shape(0)));
  auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    out[static_cast<size_t>(i)] = {r(i, 0), r(i, 1), r(i, 2)};
    if (!out[static_cast<size_t>(i)].allFinite())
      throw py::value_error(std::string(what) + ": row " + std::to_string(i) + " is not finite");
  }
  return out;
}

// The vehicle's pipeline (local map, then the global map) on world rays, as
// helimap-bench and the processes run it: rays in batches of `batch`, the local
// window following each batch's last origin.
Map mapRays(const py::array_t<double, py::array::c_style | py::array::forcecast>& origins,
            const py::array_t<double, py::array::c_style | py::array::forcecast>& ends,
            const py::array_t<bool, py::array::c_style | py::array::forcecast>& hits,
            const std::optional<py::array_t<double, py::array::c_style | py::array::forcecast>>& times,
            double cell_size, std::vector<int> dims, size_t batch, double min_cell) {
  const auto o = rows(origins, "origins"), e = rows(ends, "ends");
  if (o.size() != e.size()) throw py::value_error("origins and ends must have the same number of rows");
  if (hits.ndim() != 1 || static_cast<size_t>(hits.shape(0)) != o.size())
    throw py::value_error("hits must be an (N,) array of booleans, one per ray");
  std::vector<double> t;
  if (times) {
    if (times->ndim() != 1 || static_cast<size_t>(times->shape(0)) != o.size())
      throw py::value_error("times must be an (N,) array of seconds, one per ray");
    auto tr = times->unchecked<1>();
    for (py::ssize_t i = 0; i < tr.shape(0); ++i) t.push_back(tr(i));
  }
  if (dims.size() != 3) throw py::value_error("dims must be 3 cell counts (north, east, down)");
  if (batch < 1) throw py::value_error("batch must be >= 1");
  core::LocalStageOptions lo;
  lo.local_map.dims = {dims[0], dims[1], dims[2]};
  lo.local_map.cell_size_m = cell_size;
  lo.local_map.desired_offset_m = Vec3(dims[0] * cell_size / 2, dims[1] * cell_size / 2, dims[2] * cell_size / 2);
  lo.local_map.max_deviation_m = 2 * cell_size;
  core::GlobalStageOptions go;
  go.tree.min_cell_size_m = min_cell > 0 ? min_cell : cell_size;
  go.tree.initial_box = {Vec3(-128, -128, -32), Vec3(128, 128, 32)};
  go.tree.merge_tolerance = 1600;  // as config/global_mapper.yaml
  go.tree.merge_across_sign = false;
  try {
    lo.local_map.validate();
    go.tree.validate();
  } catch (const std::exception& ex) {
    throw py::value_error(ex.what());
  }
  core::VehicleMapper vm(lo, go);
  auto h = hits.unchecked<1>();
  std::vector<core::WorldRay> b;
  {
    py::gil_scoped_release nogil;
    for (size_t i = 0; i < o.size(); i += batch) {
      b.clear();
      for (size_t k = i; k < std::min(o.size(), i + batch); ++k)
        b.push_back({o[k], e[k], h(static_cast<py::ssize_t>(k))});
      const double ts = t.empty() ? std::numeric_limits<double>::quiet_NaN() : t[std::min(o.size(), i + batch) - 1];
      vm.integrateRays(b, b.back().origin, ts);
    }
    vm.finish();
  }
  return Map(vm.tree());
}

}  // namespace

PYBIND11_MODULE(helimap, m) {
  m.doc() =
      "helimap: saved maps (.hmap) and their queries, and the mapping core on arrays of rays. Coordinates are "
      "NED metres (north, east, down); values: > 0 occupied, < 0 free, 0 unknown.";
  py::class_<Map>(m, "Map", "A global map (a kd-tree): a vehicle's, the shared one, or one built by map_rays.")
      .def("at", &Map::at, py::arg("point"),
           "The leaf holding the point: {'value', 'lo', 'hi'}, or None outside the map.")
      .def("box", &Map::box, py::arg("lo"), py::arg("hi"),
           "Leaves over the box: {'occupied', 'free', 'unknown', 'occupied_volume_m3'}.")
      .def("ray", &Map::ray, py::arg("origin"), py::arg("direction"), py::arg("max_range"),
           "Distance to the first occupied leaf along the ray, or None.")
      .def("clearance", &Map::clearance, py::arg("point"), py::arg("radius"),
           "Distance from the point to the nearest occupied leaf within radius, or None.")
      .def("plan", &Map::plan, py::arg("start"), py::arg("goal"), py::arg("clearance") = 1.0,
           py::arg("unknown_is_free") = false,
           "A path keeping `clearance` from occupied cells: an (N, 3) array of waypoints, or None.")
      .def("leaves", &Map::leaves, py::arg("include_free") = false, py::arg("threshold") = 0,
           "The occupied leaves (value > threshold; with include_free also the free ones) as numpy arrays "
           "(lo (N, 3), hi (N, 3), value (N,)).")
      .def("save", &Map::save, py::arg("path"), "Writes the map as a .hmap file (atomically).")
      .def_property_readonly("leaf_count", [](const Map& s) { return s.tree().leafCount(); })
      .def_property_readonly("node_count", [](const Map& s) { return s.tree().nodeCount(); })
      .def_property_readonly("min_cell_size", [](const Map& s) { return s.tree().options().min_cell_size_m; })
      .def_property_readonly("root_box", [](const Map& s) {
        return py::make_tuple(tuple3(s.tree().rootBox().lo), tuple3(s.tree().rootBox().hi));
      });
  m.def("load", &load, py::arg("path"),
        "Loads a saved map: a vehicle's map (.hmap) or the shared map (shared.hmap). ValueError names what is wrong.");
  m.def("map_rays", &mapRays, py::arg("origins"), py::arg("ends"), py::arg("hits"), py::arg("times") = py::none(),
        py::arg("cell_size") = 0.5, py::arg("dims") = std::vector<int>{80, 80, 12}, py::arg("batch") = 25,
        py::arg("min_cell") = 0.0,
        "Maps world rays with the vehicle's pipeline (the local map with the default rules, then the global map): "
        "origins and ends (N, 3), hits (N,) (False: no return, free to the end), times (N,) seconds (optional: "
        "end points are confirmed within local_map.clamped.confirm_s of each other). Returns a Map.");
}

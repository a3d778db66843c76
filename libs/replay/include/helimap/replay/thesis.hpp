// The thesis' results (its §8.2 and Figures 8-3, 8-5 to 8-11) as experiments
// on helimap's own pipeline (simulateMission): what helimap-thesis prints and
// draws and what tests/unit/test_thesis_figures.cpp checks. Pure: the caller
// loads the files and draws the pictures (docs/thesis-reproduction.md).
#pragma once

#include "helimap/core/window_frame.hpp"
#include "helimap/replay/simulate.hpp"

#include <memory>
#include <string>
#include <vector>

namespace helimap::replay {

// The thesis' example flight over the urban block with its scanner.
struct ThesisScene {
  core::World world;
  core::FlightPlan flight;  // config/flights/thesis-example.yaml
  core::RangefinderModel laser;
  // The middle of the flight's horizontal extent (where §8.2.2's 300 x 300 ft map is placed).
  [[nodiscard]] core::Vec3 flightCentre() const;
};

// ---- §8.2.2: the global map's size and cost over the mission ----
struct ThesisTableRow {
  std::string name;
  SimulatedSummary sum;
  size_t leaves = 0, nodes = 0, max_nodes = 0, occupied_leaves = 0;
  size_t bytes = 0;  // the kd-tree's memory (KdTree::memoryBytes)
  std::shared_ptr<core::KdTree> tree;
  // over the mission, once a second: mission time, nodes, global-map CPU so far (s)
  std::vector<double> t_s, nodes_over_time, global_cpu_over_time;
};
ThesisTableRow runThesisTableRow(const std::string& name, const SimulatedMission& m, const ThesisScene& scene);
// Markdown: the rows next to the thesis' figures.
std::string formatThesisTable(const std::vector<ThesisTableRow>& rows);

// Class (occupied > 0 / free < 0 / unknown) agreement of two maps at the
// points of a lattice of `step` m over `region`, where either map knows something.
struct ClassAgreement {
  size_t cells = 0, same = 0, occupied_a = 0, occupied_both = 0;
};
ClassAgreement compareClasses(const core::KdTree& a, const core::KdTree& b, const core::Box& region, double step);

// ---- §8.2.3: Figures 8-5 to 8-11 ----
struct ThesisFigure {
  std::string id;       // "8-5"
  std::string caption;  // what the thesis says the figure shows
  double t_s = 0;
  core::Vec3 sensor{0, 0, 0};
  core::WindowFrame local;               // the local map at that moment
  std::shared_ptr<core::KdTree> global;  // the global map at that moment
  // in numbers
  size_t local_known = 0, local_occupied = 0;
  double local_z_lo = 0, local_z_hi = 0;  // the window's z extent (NED down)
  size_t global_occupied = 0;
  double global_occupied_z_lo = 0, global_occupied_z_hi = 0;  // of the occupied leaves' centres
  std::vector<std::string> local_sees, global_sees;           // buildings with occupied cells within 1.5 m
  std::vector<std::string> global_sees_below;  // the same, of occupied leaves wholly below the local window
};
// Throws std::invalid_argument when the flight is not thesis-example.yaml's shape
// (take-off, hover, 3 waypoints, waypoint + hover, 2 waypoints, orbit, waypoint, land).
std::vector<ThesisFigure> runThesisFigures(const SimulatedMission& m, const ThesisScene& scene);
std::string formatThesisFigures(const std::vector<ThesisFigure>& figs);

// ---- §8.2.1, Figure 8-3: errors of sigma 10 ft against a wall ----
// The thesis' Figure 8-3 puts the errors in the laser's ranges; kNavigation puts
// them in the nav estimate's position instead (white, on every pose).
enum class Figure83Errors { kRange, kNavigation };
struct Figure83 {
  Figure83Errors errors = Figure83Errors::kRange;
  double sigma_m = 0;
  std::string building;  // the wall's building (office_a)
  double t_s = 0;        // the moment (hovering in front of it)
  core::WindowFrame local;
  std::shared_ptr<core::KdTree> global;
  // occupied cells of the global map at the helicopter's height in front of the
  // wall, by distance from the wall's plane (m, + in front): the smear
  std::vector<double> occupied_offsets_m;
  double smear_m = 0;         // the band holding 90 % of them (5th to 95th percentile)
  size_t occupied_exact = 0;  // the same cells without range errors
  double smear_exact_m = 0;
  // the same in the local map (its 4 ft cells resolve the smear better than the tree's leaves)
  size_t local_cells = 0, local_cells_exact = 0;
  double local_smear_m = 0, local_smear_exact_m = 0;
  double wall_coverage = 0;        // of the wall's length in view, the part with an occupied cell within 1.5 m
  double wall_coverage_exact = 0;  // the same without range errors
};
Figure83 runFigure83(const SimulatedMission& m, const ThesisScene& scene, double sigma_m,
                     Figure83Errors errors = Figure83Errors::kRange);
std::string formatFigure83(const Figure83& f);

}  // namespace helimap::replay

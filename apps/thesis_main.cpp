// helimap-thesis: the thesis' §8.2 experiments and Figures 8-3, 8-5 to 8-11,
// run offline on the code the mappers fly (replay::simulateMission), with the
// components' own config files, and printed next to the thesis' figures.
// See docs/thesis-reproduction.md.
#include "helimap/render/image.hpp"
#include "thesis_setup.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

using namespace helimap;

namespace {

constexpr double kFt = 0.3048;

std::string usage() {
  return "usage: helimap-thesis [--source DIR] [--figures DIR] [--runs table|figures|all]\n"
         "\n"
         "Flies the thesis' example flight (config/flights/thesis-example.yaml) over the urban block\n"
         "(config/worlds/urban.yaml) with the thesis' scanner (config/laser_calib.yaml: 500 Hz, 25\n"
         "samples per update) through helimap's local and global mapping stages, offline and in\n"
         "mission time (the code the mappers run, no DDS), and prints:\n"
         "  table    the §8.2.2 table: global-map cells, memory and update cost for config/thesis.yaml\n"
         "           (appendix D's parameters), for §8.2.2's (300 x 300 x 100 ft, 10 ft cells, conglomeration\n"
         "           factor 10) with the global map updated at 5 Hz and at 1 Hz, and for helimap's defaults\n"
         "           (config/local_mapper.yaml, config/global_mapper.yaml);\n"
         "  figures  Figures 8-5 to 8-11 (the local and global maps at the moments §8.2.3 describes) and\n"
         "           Figure 8-3 (range errors of sigma 10 ft), in numbers, and as PNG files in --figures DIR.\n"
         "--source DIR  the helimap source tree (for config/); default: the one this was built from.\n"
         "Exit status: 0 done, 1 a file or run failed (the message names it), 2 bad arguments.\n";
}

void drawFigure(const std::string& path, const std::string& title, const core::WindowFrame& local,
                const core::KdTree& global, const replay::ThesisScene& scene) {
  render::RenderOptions ro;
  ro.region = core::Box{core::Vec3(-25, -70, -40), core::Vec3(80, 45, 1)};
  ro.px_per_m = 5;
  ro.world = &scene.world;
  ro.title = "global map (kd-tree), " + title;
  const render::Picture g = render::renderTopDown(global, ro);
  const render::Picture l = render::renderLocalWindow(local, "local map, " + title, 10);
  render::Picture::beside(l, g).write(path);
}

}  // namespace

int main(int argc, char** argv) {
  std::string source = HELIMAP_SOURCE_DIR, figures, runs = "all";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << usage();
      return 0;
    }
    if (a == "--source" && i + 1 < argc) {
      source = argv[++i];
    } else if (a == "--figures" && i + 1 < argc) {
      figures = argv[++i];
    } else if (a == "--runs" && i + 1 < argc) {
      runs = argv[++i];
      if (runs != "table" && runs != "figures" && runs != "all") {
        std::cerr << "helimap-thesis: --runs takes table, figures or all, got '" << runs << "'\n";
        return 2;
      }
    } else {
      std::cerr << "helimap-thesis: unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  try {
    const replay::ThesisScene scene = thesis::thesisScene(source);
    std::printf("# helimap-thesis --source %s%s%s --runs %s\n", source.c_str(), figures.empty() ? "" : " --figures ",
                figures.c_str(), runs.c_str());
    std::printf(
        "# config/flights/thesis-example.yaml over config/worlds/urban.yaml; laser %.0f Hz, %d samples a "
        "sweep, range sigma %.3f m\n",
        scene.laser.cal.sample_rate_hz, scene.laser.cal.samples_per_sweep, scene.laser.range_sigma_m);

    if (runs == "table" || runs == "all") {
      // §8.2.2: a 300 ft x 300 ft x 100 ft map, 10 ft minimum cells, conglomeration factor 10, placed
      // over the flight (its middle at the flight's), 5 ft below the ground as appendix D's box
      const core::Vec3 mid = scene.flightCentre();
      char lo[160], hi[160];
      std::snprintf(lo, sizeof lo, "tree.initial_box_lo_m=[%.4f, %.4f, %.4f]", mid.x() - 150 * kFt, mid.y() - 150 * kFt,
                    5 * kFt - 100 * kFt);
      std::snprintf(hi, sizeof hi, "tree.initial_box_hi_m=[%.4f, %.4f, %.4f]", mid.x() + 150 * kFt, mid.y() + 150 * kFt,
                    5 * kFt);
      const std::vector<std::string> s822{lo, hi, "tree.min_cell_size_m=3.048", "tree.merge_tolerance=10"};
      std::vector<replay::ThesisTableRow> rows;
      rows.push_back(replay::runThesisTableRow(
          "thesis mode, appendix D (config/thesis.yaml): 600x600x65 ft, 5 ft, tol 3, global 5 Hz",
          thesis::thesisMission(source, scene), scene));
      rows.push_back(replay::runThesisTableRow("thesis mode, §8.2.2: 300x300x100 ft, 10 ft, tol 10, global 5 Hz",
                                               thesis::thesisMission(source, scene, {}, s822), scene));
      rows.push_back(replay::runThesisTableRow("thesis mode, §8.2.2, global 1 Hz (update_rate 20)",
                                               thesis::thesisMission(source, scene, {"update_rate=20"}, s822), scene));
      rows.push_back(replay::runThesisTableRow(
          "helimap defaults (config/local_mapper.yaml, config/global_mapper.yaml), batches of 2",
          thesis::missionFrom(source + "/config/local_mapper.yaml", source + "/config/global_mapper.yaml", false, scene,
                              {}, {}, 2),
          scene));
      std::printf("\n%s", replay::formatThesisTable(rows).c_str());
      if (!figures.empty()) {
        std::filesystem::create_directories(figures);
        // the three thesis-mode runs over the mission (the default run's tree is 80 times larger: its own panel
        // would flatten theirs)
        std::vector<render::ChartSeries> series;
        const render::Rgb colours[3] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}};
        const char* labels[3] = {"appendix D, 5 Hz", "8.2.2, 5 Hz", "8.2.2, 1 Hz"};
        for (int k = 0; k < 3; ++k)
          series.push_back({std::string("nodes: ") + labels[k], rows[k].nodes_over_time, colours[k]});
        for (int k = 0; k < 3; ++k)
          series.push_back({std::string("global-map CPU (s): ") + labels[k], rows[k].global_cpu_over_time, colours[k]});
        render::renderChart("the thesis-mode global map over the example flight", "mission time (s)", rows[0].t_s,
                            series)
            .write(figures + "/s822-over-mission.png");
      }
      const auto g = replay::compareClasses(*rows[1].tree, *rows[2].tree, rows[1].tree->options().initial_box, 1.0);
      std::printf(
          "\nglobal update at 1 Hz against 5 Hz (§8.2.2: \"little or no effect\"): the two final maps give the "
          "same class (occupied / free / unknown) to %.1f %% of the %zu known 1 m lattice points; %.1f %% of the "
          "points occupied at 5 Hz are occupied at 1 Hz\n",
          100.0 * g.same / std::max<size_t>(1, g.cells), g.cells,
          100.0 * g.occupied_both / std::max<size_t>(1, g.occupied_a));
    }

    if (runs == "figures" || runs == "all") {
      if (!figures.empty()) std::filesystem::create_directories(figures);
      const replay::SimulatedMission m = thesis::thesisMission(source, scene);
      const auto figs = replay::runThesisFigures(m, scene);
      std::printf("\n%s", replay::formatThesisFigures(figs).c_str());
      const auto wall = replay::runFigure83(m, scene, 10 * kFt);
      std::printf("\n%s", replay::formatFigure83(wall).c_str());
      const auto wall_nav = replay::runFigure83(m, scene, 10 * kFt, replay::Figure83Errors::kNavigation);
      std::printf("%s", replay::formatFigure83(wall_nav).c_str());
      if (!figures.empty()) {
        for (const auto& f : figs) {
          char t[64];
          std::snprintf(t, sizeof t, "Figure %s, t = %.1f s", f.id.c_str(), f.t_s);
          drawFigure(figures + "/figure-" + f.id + ".png", t, f.local, *f.global, scene);
        }
        drawFigure(figures + "/figure-8-3.png", "Figure 8-3, range sigma 10 ft", wall.local, *wall.global, scene);
        drawFigure(figures + "/figure-8-3-nav.png", "Figure 8-3, nav sigma 10 ft", wall_nav.local, *wall_nav.global,
                   scene);
        std::printf("\npictures: %s/figure-8-*.png (local window left, global map from above right)\n",
                    figures.c_str());
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "helimap-thesis: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

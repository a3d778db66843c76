// helimap-sim-capture: records a simulated mission as nav.csv + laser capture.
#include "helimap/config/core_options.hpp"
#include "helimap/io/files.hpp"
#include "helimap/replay/capture.hpp"

#include <iostream>

using namespace helimap;

int main(int argc, char** argv) {
  std::string flight, world = "config/worlds/urban.yaml", calib = "config/laser_calib.yaml", nav_out, laser_out;
  bool binary = false, blocks = false;
  core::RangefinderModel model;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "helimap-sim-capture: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << "usage: helimap-sim-capture --flight F.yaml --nav-out nav.csv --laser-out laser.txt\n"
                   "                           [--world W.yaml] [--calib C.yaml] [--binary | --block] [--seed N]\n"
                   "                           [--max-range-m R] [--range-sigma-m S] [--dropout P] [--spurious P]\n\n"
                   "Flies F through the world with the thesis' rangefinder and writes what the vehicle would\n"
                   "have recorded: the nav estimate (nav.csv, docs/formats.md) and the laser stream (PIC\n"
                   "ASCII lines; one binary frame per sample with --binary; 8-sample block frames with --block;\n"
                   "docs/protocols.md), line 0 at t = 0.\n";
      return 0;
    } else if (a == "--flight")
      flight = val();
    else if (a == "--world")
      world = val();
    else if (a == "--calib")
      calib = val();
    else if (a == "--nav-out")
      nav_out = val();
    else if (a == "--laser-out")
      laser_out = val();
    else if (a == "--binary")
      binary = true;
    else if (a == "--block")
      binary = blocks = true;
    else if (a == "--seed")
      model.seed = std::stoull(val());
    else if (a == "--max-range-m")
      model.max_range_m = std::stod(val());
    else if (a == "--range-sigma-m")
      model.range_sigma_m = std::stod(val());
    else if (a == "--dropout")
      model.dropout_prob = std::stod(val());
    else if (a == "--spurious")
      model.spurious_prob = std::stod(val());
    else {
      std::cerr << "helimap-sim-capture: unknown argument '" << a << "' (see --help)\n";
      return 2;
    }
  }
  if (flight.empty() || nav_out.empty() || laser_out.empty()) {
    std::cerr << "helimap-sim-capture: --flight, --nav-out and --laser-out are required (see --help)\n";
    return 2;
  }
  try {
    const auto f = config::loadFlightPlan(flight);
    const auto w = config::loadWorld(world);
    model.cal = config::loadCalibration(calib);
    const auto c = replay::simulateCapture(f.plan, f.noise, w, model, binary, 100.0, blocks);
    io::atomicWriteFile(nav_out, c.nav_csv);
    io::atomicWriteFile(laser_out, c.laser);
    std::cout << "wrote " << nav_out << " (" << c.truth.size() << " poses) and " << laser_out << " ("
              << c.samples.size() << " samples, " << c.samples.size() / model.cal.sample_rate_hz << " s)\n";
  } catch (const std::exception& e) {
    std::cerr << "helimap-sim-capture: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

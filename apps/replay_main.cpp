// helimap-replay --nav nav.csv --laser laser.txt --calib laser_calib.yaml [--config FILE]
//                --export-csv map.csv [--save map.hmap] [--binary] [--laser-t0 S] [--include-free]
#include "helimap/config/core_options.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/replay/replay.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>

using namespace helimap;

namespace {
void describe(config::Schema& s, replay::Options& o) {
  s.section("local_map", [&](config::Schema& l) { config::describe(l, o.local_map); });
  s.section("tree", [&](config::Schema& t) { config::describe(t, o.tree); });
  s.section("filter", [&](config::Schema& f) { config::describe(f, o.filter); });
  s.field("update_rate", o.update_rate, "global update every N batches", {1, 1e6});
  s.field("conglomerate_tolerance", o.conglomerate_tolerance, "local conglomeration tolerance", {0, 1e9});
  s.field("max_extrapolation_ms", o.max_extrapolation_ms, "never extrapolate a pose further", {0, 1e4});
  s.field("max_pose_gap_ms", o.max_pose_gap_ms, "never interpolate across a larger nav gap", {1, 6e4});
}

int usage(int code) {
  (code ? std::cerr : std::cout)
      << "usage: helimap-replay --nav nav.csv --laser laser.txt --calib laser_calib.yaml [--config FILE]\n"
         "                      --export-csv map.csv [--save map.hmap] [--binary] [--laser-t0 S] [--include-free]\n"
         "                      [--trace-csv trace.csv]\n"
         "                      [--print-config]\n\n"
         "Replays a recorded mission offline, as fast as it can: the driver's parsing and\n"
         "plausibility checks, per-sample pose interpolation, the local map and the global map\n"
         "(no DDS). Writes the global map as the export CSV (docs/formats.md) and prints a summary.\n"
         "  --config FILE   options (local_map:, tree:, filter:, update_rate, ...; see --print-config)\n"
         "  --binary        the capture holds binary frames (single-sample or 8-sample blocks, mixed) instead of\n"
         "                  PIC ASCII lines\n"
         "  --laser-t0 S    nav time of the capture's first line (default 0)\n"
         "  --trace-csv F   one row per mission second: t_s, north_m, east_m, distance_m, tree_bytes, leaves,\n"
         "                  cpu_s, max_batch_ms (memory and CPU against distance flown; mapctl chart draws it)\n"
         "Exit: 0 done, 1 a file could not be read or is unusable, 2 bad arguments or config.\n";
  return code;
}
}  // namespace

int main(int argc, char** argv) {
  std::string nav, laser, calib, cfg, csv, save, trace_csv;
  bool include_free = false, print = false;
  replay::Options opt;
  opt.tree.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
  double t0 = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto val = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "helimap-replay: " << a << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h")
      return usage(0);
    else if (a == "--nav")
      nav = val();
    else if (a == "--laser")
      laser = val();
    else if (a == "--calib")
      calib = val();
    else if (a == "--config")
      cfg = val();
    else if (a == "--export-csv")
      csv = val();
    else if (a == "--save")
      save = val();
    else if (a == "--trace-csv")
      trace_csv = val();
    else if (a == "--binary")
      opt.binary = true;
    else if (a == "--include-free")
      include_free = true;
    else if (a == "--print-config")
      print = true;
    else if (a == "--laser-t0") {
      char* end = nullptr;
      const std::string v = val();
      t0 = std::strtod(v.c_str(), &end);
      if (v.empty() || *end) {
        std::cerr << "helimap-replay: --laser-t0 expects seconds, got '" << v << "'\n";
        return 2;
      }
    } else {
      std::cerr << "helimap-replay: unknown argument '" << a << "'\n";
      return usage(2);
    }
  }
  if (print) {
    std::cout << config::dump([&](config::Schema& s) { describe(s, opt); });
    return 0;
  }
  if (nav.empty() || laser.empty() || calib.empty() || csv.empty()) {
    std::cerr << "helimap-replay: --nav, --laser, --calib and --export-csv are required\n";
    return usage(2);
  }
  opt.laser_t0_s = t0;
  core::LaserCalibration cal;
  try {
    if (!cfg.empty()) config::loadFile(cfg, [&](config::Schema& s) { describe(s, opt); });
    cal = config::loadCalibration(calib);
  } catch (const config::ConfigError& e) {
    std::cerr << "helimap-replay: bad configuration: " << e.what() << "\n";
    return 2;
  }
  try {
    core::KdTree tree(opt.tree);
    const bool tty = isatty(1);
    std::string rows = "t_s,north_m,east_m,distance_m,tree_bytes,leaves,cpu_s,max_batch_ms\n";
    std::function<void(const replay::TracePoint&)> trace;
    if (!trace_csv.empty())
      trace = [&](const replay::TracePoint& p) {
        char b[256];
        std::snprintf(b, sizeof b, "%.1f,%.2f,%.2f,%.2f,%zu,%zu,%.4f,%.3f\n", p.mission_s, p.sensor.x(), p.sensor.y(),
                      p.distance_m, p.tree_bytes, p.leaves, p.cpu_s, p.max_batch_ms);
        rows += b;
      };
    const auto s = replay::run(
        opt, nav, laser, cal, tree,
        [&](double f) {
          if (!tty) return;
          const int w = 40, k = static_cast<int>(f * w);
          std::printf("\r[%s%s] %3d%%", std::string(k, '#').c_str(), std::string(w - k, '.').c_str(),
                      static_cast<int>(f * 100));
          std::fflush(stdout);
        },
        trace);
    if (!trace_csv.empty()) io::atomicWriteFile(trace_csv, rows);
    if (tty) std::printf("\n");
    io::writeMapCsvFile(tree, csv, include_free);
    if (!save.empty()) io::atomicWriteFile(save, core::encodeMap(tree, "source=helimap-replay\n"));
    std::printf("replay: %s + %s\n", nav.c_str(), laser.c_str());
    std::printf("  nav rows: %llu used, %llu rejected\n", (unsigned long long)s.nav_rows,
                (unsigned long long)s.nav_rejected);
    for (const auto& e : s.nav_errors) std::printf("    %s\n", e.c_str());
    std::printf(
        "  samples: %llu lines (%.1f s at %.0f Hz): %llu hits, %llu misses (%llu angles recovered), %llu without pose, "
        "%llu outside the grid\n",
        (unsigned long long)s.lines, s.mission_s, cal.sample_rate_hz, (unsigned long long)s.hits,
        (unsigned long long)s.misses, (unsigned long long)s.recovered_angles, (unsigned long long)s.no_pose,
        (unsigned long long)s.outside_grid);
    std::printf("  rejected:");
    if (s.rejected.empty()) std::printf(" none");
    for (const auto& [k, v] : s.rejected) std::printf(" %s=%llu", k.c_str(), (unsigned long long)v);
    std::printf("\n");
    if (opt.binary) {
      std::printf(
          "  binary: %llu frames, %llu blocks, %llu CRC failures, %llu slots lost, %llu frames out of order "
          "(dropped), %llu sequence restarts\n",
          (unsigned long long)s.frames, (unsigned long long)s.blocks, (unsigned long long)s.bad_crc,
          (unsigned long long)s.lost_slots, (unsigned long long)s.out_of_order_frames,
          (unsigned long long)s.sequence_restarts);
      if (s.out_of_order_frames || s.sequence_restarts)
        std::fprintf(stderr,
                     "helimap-replay: warning: %llu frames came out of order (duplicated or swapped; dropped) and the "
                     "sequence restarted %llu times: the capture is not one clean stream\n",
                     (unsigned long long)s.out_of_order_frames, (unsigned long long)s.sequence_restarts);
    }
    std::printf("  global map: %zu leaves, %zu nodes, %zu bytes\n", s.leaves, s.nodes, s.memory_bytes);
    std::printf("  time: %.3f s (%.0f samples/s); longest batch (local map + global update + conglomeration) %.2f ms\n",
                s.seconds, s.lines / std::max(1e-9, s.seconds), s.max_batch_ms);
    std::printf("  wrote %s%s%s\n", csv.c_str(), save.empty() ? "" : " and ", save.c_str());
  } catch (const std::exception& e) {
    std::cerr << "helimap-replay: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

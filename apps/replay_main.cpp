// helimap-replay --nav nav.csv --laser laser.txt --calib laser_calib.yaml [--config FILE]
//                --export-csv map.csv [--save map.hmap] [--binary] [--laser-t0 S] [--include-free]
// helimap-replay --score world.yaml --flight flight.yaml --calib laser_calib.yaml [--config FILE] ...
#include "helimap/config/core_options.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/render/image.hpp"
#include "helimap/replay/accuracy.hpp"
#include "helimap/replay/replay.hpp"
#include "replay_mcap.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>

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
  config::describePoseUncertainty(s, o.pose_uncertainty, o.max_position_sigma_m);
  s.field("fix_rate_hz", o.fix_rate_hz, "--position-fix: fixes per second while the nav is DEGRADED", {0.01, 100});
  s.section("fixer", [&](config::Schema& f) { config::describe(f, o.fixer); });
  s.section("fusion", [&](config::Schema& f) { config::describe(f, o.fusion); });
}

int usage(int code) {
  (code ? std::cerr : std::cout)
      << "usage: helimap-replay --nav nav.csv --laser laser.txt --calib laser_calib.yaml [--config FILE]\n"
         "                      --export-csv map.csv [--save map.hmap] [--binary] [--laser-t0 S] [--include-free]\n"
         "                      [--trace-csv trace.csv]\n"
         "                      [--print-config]\n"
         "       helimap-replay --score world.yaml --flight flight.yaml --calib laser_calib.yaml [--config FILE]\n"
         "                      [--resolution 0.5,0.25] [--spurious P] [--range-sigma M] [--dropout P]\n"
         "                      [--picture PREFIX]\n"
         "       (either: [--position-fix REFERENCE.hmap] [--fix-trace fix.csv])\n"
         "       helimap-replay --mcap FILE.mcap [--topics T1,T2] [--vehicle N] [--speed X | --full] [--wait S]\n"
         "                      [--keep-stamps] [--domain D]\n\n"
         "Replays a recorded mission offline, as fast as it can: the driver's parsing and\n"
         "plausibility checks, per-sample pose interpolation, the local map and the global map\n"
         "(no DDS). Writes the global map as the export CSV (docs/formats.md) and prints a summary.\n"
         "  --config FILE   options (local_map:, tree:, filter:, update_rate, ...; see --print-config)\n"
         "  --binary        the capture holds binary frames (single-sample or 8-sample blocks, mixed) instead of\n"
         "                  PIC ASCII lines\n"
         "  --laser-t0 S    nav time of the capture's first line (default 0)\n"
         "  --trace-csv F   one row per mission second: t_s, north_m, east_m, distance_m, tree_bytes, leaves,\n"
         "                  cpu_s, max_batch_ms (memory and CPU against distance flown; mapctl chart draws it)\n"
         "  --position-fix R  position fixes from the map while the nav is DEGRADED (a GPS dropout): the\n"
         "                  laser's end points registered against the map file R and fused into the poses the\n"
         "                  map is made with, as helimap-position-fix and the nav source do in flight\n"
         "                  (docs/position-fix.md); with --score the position error against the true flight is\n"
         "                  printed (and without it, the raw estimate's), --fix-trace F writes it per nav row:\n"
         "                  t_s, raw_error_m, error_m, degraded, raw_error_north_m, raw_error_east_m\n"
         "--score: an accuracy report. Simulates the flight through the world (the laser with P spurious\n"
         "returns, default 0.01, range noise M, default 0.05 m, dropouts, default 0.01), replays it through\n"
         "helimap and OctoMap (insertRay, the same samples), and scores both against the world at each\n"
         "resolution: precision, recall, F1, ghosts (occupied where there is nothing), misses, recall of the\n"
         "cells a true beam ended in. --picture writes PREFIX-<res>.png per map: ghosts and misses from above.\n"
         "--mcap: publishes a recording of helimap-record (its cdr channels) into a running mission, at the\n"
         "recorded pace (log times; --speed X: X times faster; --full: as fast as DDS takes it), after its\n"
         "readers match (--wait S, default 10). --topics: only these (e.g. scan,nav: a vehicle's inputs, to run\n"
         "fresh mappers on them); --vehicle N: only vehicle N's samples, written in its partition (with DDS\n"
         "Security, HELIMAP_IDENTITY a vehicle:N identity). Each sample is checked against its IDL type before it\n"
         "is read; a damaged one is counted and left out. The stamps (*stamp_ns, mission time) are moved by one\n"
         "offset onto the running mission's clock (helimap/clock), the first replayed becoming its now: its\n"
         "processes refuse samples far from their clock (--keep-stamps: as recorded). Set CYCLONEDDS_URI as the\n"
         "mission's.\n"
         "Exit: 0 done, 1 a file could not be read or is unusable, 2 bad arguments or config, 3 DDS refused.\n";
  return code;
}
void printScore(const char* who, const replay::AccuracyScore& s, size_t leaves, double secs) {
  std::printf(
      "  %-8s precision %.4f  recall %.4f  F1 %.4f  ghosts %6zu  misses %6zu  hit-cell recall %.4f  (%zu leaves, "
      "%.2f s)\n",
      who, s.precision, s.recall, s.f1, s.ghosts, s.misses, s.hit_recall, leaves, secs);
  std::printf("  %-8s ghosts by the nearest surface: %zu within one cell, %zu within two, %zu farther\n", "",
              s.ghosts_adjacent, s.ghosts_near, s.ghosts_far);
}

int scoreMode(replay::Options opt, const std::string& cfg, const std::string& world_file,
              const std::string& flight_file, const std::string& calib, const std::vector<double>& resolutions,
              double spurious, double sigma, double dropout, const std::string& picture, const std::string& fix_trace) {
  core::World world;
  core::RangefinderModel model;
  config::FlightFile fl;
  try {
    if (!cfg.empty()) config::loadFile(cfg, [&](config::Schema& s) { describe(s, opt); });
    model.cal = config::loadCalibration(calib);
    world = config::loadWorld(world_file);
    fl = config::loadFlightPlan(flight_file);
  } catch (const std::exception& e) {
    std::cerr << "helimap-replay: " << e.what() << "\n";
    return 2;
  }
  model.spurious_prob = spurious;
  model.range_sigma_m = sigma;
  model.dropout_prob = dropout;
  model.max_range_m = model.cal.max_range_m;
  try {
    const auto cap = replay::simulateCapture(fl.plan, fl.noise, world, model, false);
    std::printf("score: %s flown through %s: %zu samples (%.1f s), spurious %.3f, range sigma %.3f m, dropouts %.3f\n",
                flight_file.c_str(), world_file.c_str(), cap.samples.size(),
                cap.samples.size() / model.cal.sample_rate_hz, spurious, sigma, dropout);
    for (double res : resolutions) {
      // the position error against the true flight while the nav is DEGRADED (raw estimate, and as mapped)
      double ss_raw = 0, ss = 0, worst_raw = 0, worst = 0;
      size_t n = 0;
      std::string rows = "t_s,raw_error_m,error_m,degraded,raw_error_north_m,raw_error_east_m\n";
      const double rate = cap.truth.size() > 1 ? 1e9 / double(cap.truth[1].stamp_ns - cap.truth[0].stamp_ns) : 100;
      opt.on_pose = [&](int64_t t, const core::Vec3& used, const core::Vec3& raw, bool degraded) {
        const double x = double(t - cap.truth.front().stamp_ns) * 1e-9 * rate;
        const size_t i = std::min(cap.truth.size() - 1, static_cast<size_t>(std::max(0.0, std::round(x))));
        const core::Vec3& tr = cap.truth[i].pose.position;
        const double er = (raw - tr).head<2>().norm(), e = (used - tr).head<2>().norm();
        if (!fix_trace.empty()) {
          char b[128];
          std::snprintf(b, sizeof b, "%.3f,%.4f,%.4f,%d,%.4f,%.4f\n", t * 1e-9, er, e, degraded ? 1 : 0,
                        raw.x() - tr.x(), raw.y() - tr.y());
          rows += b;
        }
        if (!degraded) return;
        ss_raw += er * er;
        ss += e * e;
        worst_raw = std::max(worst_raw, er);
        worst = std::max(worst, e);
        ++n;
      };
      const auto c = replay::compare(opt, cap, world, model.cal, model.max_range_m, res, !picture.empty());
      if (n > 0) {
        std::printf(
            "position while DEGRADED (%zu nav rows): raw estimate rms %.3f m (worst %.3f), %s rms %.3f m "
            "(worst %.3f)\n",
            n, std::sqrt(ss_raw / n), worst_raw, opt.fix_reference ? "with position fixes" : "as mapped",
            std::sqrt(ss / n), worst);
        if (opt.fix_reference) {
          std::string st;
          uint64_t total = 0;
          for (const auto& [k, v] : c.replay.fixes) {
            st += " " + k + "=" + std::to_string(v);
            total += v;
          }
          std::printf("  fixes: %llu (%.1f per s of dropout):%s; fused %llu; CPU %.3f s (%.2f ms a fix)\n",
                      (unsigned long long)total, total / (n / rate), st.c_str(),
                      (unsigned long long)c.replay.fixes_fused, c.replay.fix_cpu_s,
                      total ? 1e3 * c.replay.fix_cpu_s / double(total) : 0.0);
        }
      }
      if (!fix_trace.empty()) {
        std::ofstream(fix_trace) << rows;
        std::printf("  wrote %s\n", fix_trace.c_str());
      }
      std::printf("resolution %.3g m: %zu cells crossed by true beams, %zu of them hold a true end point\n", res,
                  c.helimap.crossed, c.helimap.hit_cells);
      std::string rej;
      for (const auto& [k, v] : c.replay.rejected) rej += " " + k + "=" + std::to_string(v);
      std::printf("  replay: %llu hits, %llu misses, %llu angles recovered, rejected:%s\n",
                  (unsigned long long)c.replay.hits, (unsigned long long)c.replay.misses,
                  (unsigned long long)c.replay.recovered_angles, rej.empty() ? " none" : rej.c_str());
      printScore("helimap", c.helimap, c.helimap_leaves, c.helimap_s);
      printScore("octomap", c.octomap, c.octomap_leaves, c.octomap_s);
      std::printf(
          "  free space inside buildings (carved through walls; not scored): helimap %.1f m^3, octomap %.1f m^3\n",
          c.helimap_free_inside_m3, c.octomap_free_inside_m3);
      if (picture.empty()) continue;
      const core::Box b = world.bounds();
      render::RenderOptions ro;
      ro.region = {core::Vec3(b.lo.x() - 15, b.lo.y() - 15, -1e3), core::Vec3(b.hi.x() + 15, b.hi.y() + 15, 1e3)};
      ro.world = &world;
      ro.px_per_m = std::clamp(900.0 / std::max(1.0, ro.region.size().y()), 1.0, 12.0);
      const std::vector<render::BoxClass> classes{
          {"found", {150, 150, 150}, 0}, {"ghost", {215, 40, 40}, 2}, {"missed", {40, 80, 215}, 1}};
      for (const auto& [who, marks] :
           {std::pair{"helimap", &c.helimap_marks}, std::pair{"octomap", &c.octomap_marks}}) {
        std::vector<render::ClassifiedBox> boxes;
        boxes.reserve(marks->size());
        for (const auto& m : *marks) boxes.push_back({m.box, static_cast<uint8_t>(m.mark)});
        char name[64];
        std::snprintf(name, sizeof name, "-%s-%g.png", who, res);
        ro.title = std::string(who) + " at " + std::to_string(res).substr(0, 4) + " m: ghosts and misses";
        render::renderClasses(boxes, classes, ro).write(picture + name);
        std::printf("  wrote %s%s\n", picture.c_str(), name);
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "helimap-replay: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  std::string nav, laser, calib, cfg, csv, save, trace_csv, score_world, flight, picture, fix_ref, fix_trace;
  std::vector<double> resolutions{0.5, 0.25};
  double spurious = 0.01, range_sigma = 0.05, dropout = 0.01;
  bool include_free = false, print = false;
  replay::Options opt;
  opt.tree.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
  double t0 = 0;
  apps::McapReplayArgs mc;
  if (const char* env = std::getenv("HELIMAP_DOMAIN"); env && *env)
    mc.domain = static_cast<dds_domainid_t>(std::atoi(env));
  auto numberArg = [](const std::string& flag, const std::string& v, double lo, double hi) {
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (v.empty() || *end || !(x >= lo && x <= hi)) {
      std::cerr << "helimap-replay: " << flag << " expects a number in [" << lo << ", " << hi << "], got '" << v
                << "'\n";
      std::exit(2);
    }
    return x;
  };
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
    else if (a == "--score")
      score_world = val();
    else if (a == "--flight")
      flight = val();
    else if (a == "--picture")
      picture = val();
    else if (a == "--position-fix")
      fix_ref = val();
    else if (a == "--fix-trace")
      fix_trace = val();
    else if (a == "--resolution") {
      resolutions.clear();
      std::stringstream in(val());
      for (std::string t; std::getline(in, t, ',');) {
        char* end = nullptr;
        const double r = std::strtod(t.c_str(), &end);
        if (t.empty() || *end || !(r >= 0.05 && r <= 10)) {
          std::cerr << "helimap-replay: --resolution expects metres in [0.05, 10], comma separated, got '" << t
                    << "'\n";
          return 2;
        }
        resolutions.push_back(r);
      }
      if (resolutions.empty()) {
        std::cerr << "helimap-replay: --resolution needs at least one value\n";
        return 2;
      }
    } else if (a == "--spurious" || a == "--range-sigma" || a == "--dropout") {
      char* end = nullptr;
      const std::string v = val();
      const double x = std::strtod(v.c_str(), &end);
      if (v.empty() || *end || !(x >= 0 && x <= (a == "--range-sigma" ? 5.0 : 1.0))) {
        std::cerr << "helimap-replay: " << a << " expects a number in [0, " << (a == "--range-sigma" ? "5" : "1")
                  << "], got '" << v << "'\n";
        return 2;
      }
      (a == "--spurious" ? spurious : a == "--dropout" ? dropout : range_sigma) = x;
    } else if (a == "--binary")
      opt.binary = true;
    else if (a == "--mcap")
      mc.file = val();
    else if (a == "--topics") {
      std::stringstream in(val());
      for (std::string t; std::getline(in, t, ',');)
        if (!t.empty()) mc.topics.push_back(t);
    } else if (a == "--vehicle")
      mc.vehicle = static_cast<uint32_t>(numberArg(a, val(), 1, 1e6));
    else if (a == "--speed")
      mc.speed = numberArg(a, val(), 0.01, 1000);
    else if (a == "--full")
      mc.full = true;
    else if (a == "--keep-stamps")
      mc.restamp = false;
    else if (a == "--wait")
      mc.wait_s = numberArg(a, val(), 0, 3600);
    else if (a == "--domain")
      mc.domain = static_cast<dds_domainid_t>(numberArg(a, val(), 0, 229));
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
  if (!mc.file.empty()) return apps::replayMcap(mc);
  if (print) {
    std::cout << config::dump([&](config::Schema& s) { describe(s, opt); });
    return 0;
  }
  if (!fix_ref.empty()) {
    try {
      opt.fix_reference = std::make_shared<const core::KdTree>(io::loadAnyMap(fix_ref));
    } catch (const std::exception& e) {
      std::cerr << "helimap-replay: --position-fix: " << e.what() << "\n";
      return 1;
    }
  }
  if (!score_world.empty()) {
    if (flight.empty() || calib.empty()) {
      std::cerr << "helimap-replay: --score needs --flight and --calib\n";
      return usage(2);
    }
    return scoreMode(opt, cfg, score_world, flight, calib, resolutions, spurious, range_sigma, dropout, picture,
                     fix_trace);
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
    std::printf("  nav rows: %llu used (%llu degraded), %llu invalid (never used), %llu rejected\n",
                (unsigned long long)s.nav_rows, (unsigned long long)s.nav_degraded, (unsigned long long)s.nav_invalid,
                (unsigned long long)s.nav_rejected);
    for (const auto& e : s.nav_errors) std::printf("    %s\n", e.c_str());
    std::printf(
        "  samples: %llu lines (%.1f s at %.0f Hz): %llu hits, %llu misses (%llu angles recovered), %llu without pose, "
        "%llu outside the grid; %llu skipped and %llu weighted down for their pose's uncertainty\n",
        (unsigned long long)s.lines, s.mission_s, cal.sample_rate_hz, (unsigned long long)s.hits,
        (unsigned long long)s.misses, (unsigned long long)s.recovered_angles, (unsigned long long)s.no_pose,
        (unsigned long long)s.outside_grid, (unsigned long long)s.uncertain_pose, (unsigned long long)s.weighted);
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

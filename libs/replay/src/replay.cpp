#include "helimap/replay/replay.hpp"

#include "helimap/core/nav_log.hpp"
#include "helimap/core/pipeline.hpp"

#include <chrono>
#include <ctime>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

namespace helimap::replay {

Summary run(const Options& opt, const std::string& nav_csv, const std::string& laser_capture,
            const core::LaserCalibration& cal, core::KdTree& tree, const std::function<void(double)>& progress,
            const std::function<void(const TracePoint&)>& trace) {
  std::ifstream nav_in(nav_csv);
  if (!nav_in) throw std::runtime_error(nav_csv + ": cannot open the nav log");
  std::stringstream ss;
  ss << nav_in.rdbuf();
  std::ifstream laser(laser_capture, std::ios::binary);
  if (!laser) throw std::runtime_error(laser_capture + ": cannot open the laser capture");
  return run(opt, ss.str(), nav_csv, laser, cal, tree, progress, trace);
}

Summary run(const Options& opt, const std::string& nav_text, const std::string& nav_csv, std::istream& laser,
            const core::LaserCalibration& cal, core::KdTree& tree, const std::function<void(double)>& progress,
            const std::function<void(const TracePoint&)>& trace) {
  const auto t_start = std::chrono::steady_clock::now();
  Summary sum;
  const auto log = core::parseNavLog(nav_text, nav_csv);
  sum.nav_errors.assign(log.errors.begin(), log.errors.begin() + std::min<size_t>(log.errors.size(), 10));
  sum.nav_rejected = log.errors.size();
  if (log.rows.empty())
    throw std::runtime_error(nav_csv + ": no valid pose" + (log.errors.empty() ? "" : " (" + log.errors[0] + ")"));
  core::LocalStageOptions ls;
  ls.local_map = opt.local_map;
  ls.update_rate = opt.update_rate;
  ls.conglomerate_tolerance = opt.conglomerate_tolerance;
  // Set mode: the cells that changed; Add (thesis): the whole window, every update
  ls.snapshot_changed_only = opt.tree.add_mode == core::AddMode::kSet;
  ls.max_extrapolation_ms = opt.max_extrapolation_ms;
  ls.max_pose_gap_ms = opt.max_pose_gap_ms;
  ls.pose_uncertainty = opt.pose_uncertainty;
  ls.max_position_sigma_m = opt.max_position_sigma_m;
  ls.pose_capacity = log.rows.size() + 1;  // the whole log is known up front
  core::GlobalStageOptions gs;
  gs.tree = opt.tree;
  gs.conglomerate_every = 1;
  core::VehicleMapper mapper(ls, gs);
  // Without fixes the whole log is known up front; with them a pose's correction depends on the fixes made
  // from the samples before it, so the rows go in as the samples reach them (up to max_extrapolation past).
  const bool fixing = opt.fix_reference != nullptr;
  std::optional<core::PositionFixer> fixer;
  std::optional<core::FixFusion> fusion;
  core::PoseBuffer raw_poses(log.rows.size() + 1);
  if (fixing) {
    fixer.emplace(opt.fixer);
    fixer->setReference(opt.fix_reference, 0);
    opt.fusion.validate();
    fusion.emplace(opt.fusion);
  }
  size_t next_nav = 0;
  const auto pushNav = [&](int64_t until_ns) {
    for (; next_nav < log.rows.size(); ++next_nav) {
      const auto& r = log.rows[next_nav];
      core::StampedPose p;
      p.stamp_ns = static_cast<int64_t>(std::llround(r.t * 1e9));
      if (p.stamp_ns > until_ns) break;
      p.pose.position = core::Vec3(r.n, r.e, r.d);
      p.pose.orientation = core::Quat(core::rotationFromRpy(r.roll, r.pitch, r.yaw));
      if (r.quality == 2) {  // invalid: never integrated
        ++sum.nav_invalid;
        continue;
      }
      sum.nav_degraded += r.quality == 1;
      const core::Vec3 raw = p.pose.position;
      double sigma = r.position_sigma_m;
      if (fixing) {
        raw_poses.push(p);
        const auto c = fusion->correct(p.stamp_ns, raw, sigma, r.quality == 1);
        p.pose.position = c.position;
        sigma = c.sigma_m;
      }
      if (mapper.pushPose(p, sigma, r.quality == 1)) {
        ++sum.nav_rows;
        if (opt.on_pose) opt.on_pose(p.stamp_ns, p.pose.position, raw, r.quality == 1);
      } else {
        ++sum.nav_rejected;
      }
    }
  };
  if (!fixing) pushNav(INT64_MAX);
  laser.seekg(0, std::ios::end);
  const double total_bytes = std::max<double>(1, static_cast<double>(laser.tellg()));
  laser.seekg(0);

  core::AsciiParser ascii;
  core::BinaryParser binary;
  core::ScanFilter filter(cal, opt.filter);
  core::SensorLimits lim;
  lim.min_range_m = cal.min_range_m;
  lim.max_range_m = cal.max_range_m;
  const core::Pose mount = core::sensorMount(cal);
  const int64_t period = static_cast<int64_t>(std::llround(1e9 / cal.sample_rate_hz));
  const int64_t t0 = static_cast<int64_t>(std::llround(opt.laser_t0_s * 1e9));
  std::vector<core::TimedSample> batch;
  TracePoint row;
  bool have_pos = false;
  int64_t next_row_ns = 0;
  // a row of the trace at mission time t: the map and the CPU as they are now
  auto emitRow = [&](double t_s) {
    row.mission_s = t_s;
    row.tree_bytes = mapper.tree().memoryBytes();
    row.leaves = mapper.tree().leafCount();
    row.cpu_s = static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
    trace(row);
    row.max_batch_ms = 0;
  };
  const int64_t extrap_ns = static_cast<int64_t>(opt.max_extrapolation_ms * 1e6);
  const int64_t fix_period = static_cast<int64_t>(1e9 / opt.fix_rate_hz);
  int64_t next_fix_ns = INT64_MIN;
  // the batch's returns into the fixer's window (placed with the raw estimate), and a fix when one is due
  auto fixStep = [&] {
    const auto f0 = std::chrono::steady_clock::now();
    for (const auto& s : batch) {
      if (s.no_return) continue;
      if (const auto body = raw_poses.at(s.stamp_ns, extrap_ns, static_cast<int64_t>(opt.max_pose_gap_ms * 1e6)))
        fixer->addPoint(s.stamp_ns, core::sampleEndPoint(*body, mount, s.azimuth_rad, s.elevation_rad, s.range_m));
    }
    const int64_t last = batch.back().stamp_ns;
    if (fusion->degraded() && last >= next_fix_ns) {
      next_fix_ns = (next_fix_ns == INT64_MIN ? last : next_fix_ns) + fix_period;
      if (next_fix_ns <= last) next_fix_ns = last + fix_period;
      const auto fix = fixer->fix(fusion->correction());
      const auto st = fix->result.status;
      ++sum.fixes[std::string(core::toString(st))];
      if (st == core::FixStatus::kOk || st == core::FixStatus::kDegenerate)
        sum.fixes_fused +=
            fusion->fuse(fix->stamp_ns, fix->result.offset, fix->result.covariance) == core::FuseResult::kFused;
    }
    sum.fix_cpu_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - f0).count();
  };
  auto flushBatch = [&] {
    if (batch.empty()) return;
    const int64_t last_ns = batch.back().stamp_ns;
    if (fixing) {
      pushNav(last_ns + extrap_ns);
      fixStep();
    }
    const auto b0 = std::chrono::steady_clock::now();
    const auto c = mapper.integrate(batch, mount, lim);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - b0).count();
    sum.max_batch_ms = std::max(sum.max_batch_ms, ms);
    row.max_batch_ms = std::max(row.max_batch_ms, ms);
    if (trace && mapper.local().map().placed()) {
      const core::Vec3 p = mapper.local().map().origin() + mapper.local().map().sensorOffset();
      if (have_pos) row.distance_m += (p - row.sensor).norm();
      row.sensor = p;
      have_pos = true;
      if (last_ns >= next_row_ns) {
        emitRow(last_ns * 1e-9);
        constexpr int64_t kSec = 1'000'000'000;
        const int64_t whole = last_ns >= 0 ? last_ns / kSec : -((-last_ns + kSec - 1) / kSec);  // floor
        next_row_ns = (whole + 1) * kSec;
      }
    }
    sum.no_pose += c.no_pose;
    sum.uncertain_pose += c.uncertain_pose;
    if (c.weight < 1) sum.weighted += batch.size() - c.no_pose - c.uncertain_pose;
    for (size_t i = 0; i < c.by_result.size(); ++i) {
      const auto r = static_cast<core::SampleResult>(i);
      if (!c.by_result[i]) continue;
      if (r == core::SampleResult::kHit)
        sum.hits += c.by_result[i];
      else if (r == core::SampleResult::kMiss)
        sum.misses += c.by_result[i];
      else if (r == core::SampleResult::kOutsideGrid)
        sum.outside_grid += c.by_result[i];
      else
        sum.rejected[core::toString(r)] += c.by_result[i];
    }
    batch.clear();
  };
  auto handle = [&](const core::RawRecord& r) {
    ++sum.lines;
    if (r.kind == core::RawRecord::Kind::kRejected) {
      ++sum.rejected[core::toString(r.reason)];
      return;
    }
    core::TimedSample s;
    s.stamp_ns = t0 + static_cast<int64_t>(r.index) * period;
    s.azimuth_rad = cal.angle(r.angle_count);
    s.no_return = r.kind == core::RawRecord::Kind::kNoReturn;
    s.range_m = s.no_return ? cal.max_range_m : cal.range(r.range_count);
    if (r.angle_recovered) ++sum.recovered_angles;
    batch.push_back(s);
    if (batch.size() >= opt.batch) flushBatch();
  };
  std::vector<uint8_t> buf(1 << 16);
  std::vector<core::RawRecord> raw, filtered;
  double read = 0, last_report = 0;
  while (laser) {
    laser.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
    const auto n = laser.gcount();
    if (n <= 0) break;
    read += static_cast<double>(n);
    raw.clear();
    if (opt.binary)
      binary.feed(std::span<const uint8_t>(buf.data(), static_cast<size_t>(n)), raw);
    else
      ascii.feed(std::span<const uint8_t>(buf.data(), static_cast<size_t>(n)), raw);
    filtered.clear();
    for (const auto& r : raw) filter.push(r, filtered);
    for (const auto& r : filtered) handle(r);
    if (progress && read / total_bytes - last_report > 0.01) {
      last_report = read / total_bytes;
      progress(last_report);
    }
  }
  raw.clear();
  if (opt.binary)
    binary.finish(raw);
  else
    ascii.finish(raw);
  filtered.clear();
  for (const auto& r : raw) filter.push(r, filtered);
  filter.finish(filtered);
  for (const auto& r : filtered) handle(r);
  flushBatch();
  if (fixing) pushNav(INT64_MAX);
  // the window still in the local map goes to the global map
  mapper.finish();
  if (trace) {  // the last, partial second and the state after the final flush
    emitRow(std::max(row.mission_s, (t0 + static_cast<int64_t>(sum.lines) * period) * 1e-9));
  }
  tree = std::move(mapper.global().tree());
  if (progress) progress(1.0);
  sum.frames = binary.frames();
  sum.blocks = binary.blocks();
  sum.lost_slots = binary.lostFrames();
  sum.out_of_order_frames = binary.outOfOrder();
  sum.sequence_restarts = binary.resyncs();
  sum.bad_crc = binary.badCrc();
  sum.leaves = tree.leafCount();
  sum.nodes = tree.nodeCount();
  sum.memory_bytes = tree.memoryBytes();
  sum.mission_s = sum.lines / cal.sample_rate_hz;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return sum;
}

}  // namespace helimap::replay

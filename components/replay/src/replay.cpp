#include "helimap/replay/replay.hpp"

#include "helimap/core/nav_log.hpp"

#include <chrono>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace helimap::replay {

Summary run(const Options& opt, const std::string& nav_csv, const std::string& laser_capture,
            const core::LaserCalibration& cal, core::KdTree& tree, const std::function<void(double)>& progress) {
  const auto t_start = std::chrono::steady_clock::now();
  Summary sum;
  std::ifstream nav_in(nav_csv);
  if (!nav_in) throw std::runtime_error(nav_csv + ": cannot open the nav log");
  std::stringstream ss;
  ss << nav_in.rdbuf();
  const auto log = core::parseNavLog(ss.str(), nav_csv);
  sum.nav_errors.assign(log.errors.begin(), log.errors.begin() + std::min<size_t>(log.errors.size(), 10));
  sum.nav_rejected = log.errors.size();
  if (log.rows.empty()) throw std::runtime_error(nav_csv + ": no valid pose" + (log.errors.empty() ? "" : " (" + log.errors[0] + ")"));
  core::PoseBuffer poses(log.rows.size() + 1);
  for (const auto& r : log.rows) {
    core::StampedPose p;
    p.stamp_ns = static_cast<int64_t>(std::llround(r.t * 1e9));
    p.pose.position = core::Vec3(r.n, r.e, r.d);
    p.pose.orientation = core::Quat(core::rotationFromRpy(r.roll, r.pitch, r.yaw));
    if (poses.push(p)) ++sum.nav_rows;
    else ++sum.nav_rejected;
  }
  std::ifstream laser(laser_capture, std::ios::binary);
  if (!laser) throw std::runtime_error(laser_capture + ": cannot open the laser capture");
  laser.seekg(0, std::ios::end);
  const double total_bytes = std::max<double>(1, static_cast<double>(laser.tellg()));
  laser.seekg(0);

  core::LocalMap map(opt.local_map);
  core::AsciiParser ascii;
  core::BinaryParser binary;
  core::ScanFilter filter(cal, opt.filter);
  core::SensorLimits lim;
  lim.min_range_m = cal.min_range_m;
  lim.max_range_m = cal.max_range_m;
  core::Pose mount;
  mount.position = core::Vec3(cal.mount_offset_m[0], cal.mount_offset_m[1], cal.mount_offset_m[2]);
  mount.orientation = core::Quat(core::rotationFromRpy(cal.mount_rpy_rad[0], cal.mount_rpy_rad[1] - cal.mount_tilt_down_rad,
                                                       cal.mount_rpy_rad[2]));
  const int64_t period = static_cast<int64_t>(std::llround(1e9 / cal.sample_rate_hz));
  const int64_t t0 = static_cast<int64_t>(std::llround(opt.laser_t0_s * 1e9));
  const int64_t extrap = static_cast<int64_t>(opt.max_extrapolation_ms * 1e6);
  const int64_t gap = static_cast<int64_t>(opt.max_pose_gap_ms * 1e6);
  std::vector<core::SensorSample> batch;
  std::vector<core::SampleResult> results;
  uint64_t updates = 0;
  auto evict = [&](const core::Box& b, int32_t v, bool changed) {
    if (opt.tree.add_mode == core::AddMode::kSet && changed) tree.addBox(b, v);  // unchanged ones are in the tree
  };
  auto flushBatch = [&] {
    if (batch.empty()) return;
    map.follow(batch.back().sensor_pose.position, evict);
    results.assign(batch.size(), core::SampleResult::kHit);
    map.integrate(batch, lim, results);
    for (auto r : results) {
      if (r == core::SampleResult::kHit) ++sum.hits;
      else if (r == core::SampleResult::kMiss) ++sum.misses;
      else if (r == core::SampleResult::kOutsideGrid) ++sum.outside_grid;
      else ++sum.rejected[core::toString(r)];
    }
    batch.clear();
    if (++updates % static_cast<uint64_t>(opt.update_rate) == 0) {
      // Set mode: the cells that changed; Add (thesis): the whole window, every update
      const bool changed = opt.tree.add_mode == core::AddMode::kSet;
      for (const auto& b : map.conglomerate(opt.conglomerate_tolerance, true, changed)) tree.addBox(map.toWorld(b), b.value);
      map.clearChanged();
      tree.conglomerate();
    }
  };
  auto handle = [&](const core::RawRecord& r) {
    ++sum.lines;
    if (r.kind == core::RawRecord::Kind::kRejected) {
      ++sum.rejected[core::toString(r.reason)];
      return;
    }
    const int64_t t = t0 + static_cast<int64_t>(r.index) * period;
    const auto body = poses.at(t, extrap, gap);
    if (!body) {
      ++sum.no_pose;
      return;
    }
    core::SensorSample s;
    s.sensor_pose = body->compose(mount);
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
  if (!opt.binary) ascii.finish(raw);
  filtered.clear();
  for (const auto& r : raw) filter.push(r, filtered);
  filter.finish(filtered);
  for (const auto& r : filtered) handle(r);
  flushBatch();
  // the window still in the local map goes to the global map
  if (opt.tree.add_mode == core::AddMode::kSet)
    for (const auto& b : map.conglomerate(opt.conglomerate_tolerance, true, true)) tree.addBox(map.toWorld(b), b.value);
  tree.conglomerate();
  if (progress) progress(1.0);
  sum.leaves = tree.leafCount();
  sum.nodes = tree.nodeCount();
  sum.memory_bytes = tree.memoryBytes();
  sum.mission_s = sum.lines / cal.sample_rate_hz;
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return sum;
}

}  // namespace helimap::replay

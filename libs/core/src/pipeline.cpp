#include "helimap/core/pipeline.hpp"

#include <stdexcept>

#include <algorithm>
#include <cmath>
#include <limits>

#include <chrono>

namespace helimap::core {

Pose sensorMount(const LaserCalibration& cal) {
  Pose p;
  p.position = Vec3(cal.mount_offset_m[0], cal.mount_offset_m[1], cal.mount_offset_m[2]);
  p.orientation =
      Quat(rotationFromRpy(cal.mount_rpy_rad[0], cal.mount_rpy_rad[1] - cal.mount_tilt_down_rad, cal.mount_rpy_rad[2]));
  return p;
}

// ---- local stage -----------------------------------------------------------

LocalPipeline::LocalPipeline(const LocalStageOptions& o)
    : opt_(o), map_(o.local_map), poses_(o.pose_capacity), verifier_(o.verify) {
  if (opt_.update_rate < 1) opt_.update_rate = 1;
  if (opt_.window_cells == WindowCells::kEveryCell && opt_.snapshot_changed_only)
    throw std::invalid_argument(
        "window_cells every_cell hands on the whole window (the thesis' C.16): it needs snapshot_changed_only false");
}

bool LocalPipeline::pushPose(const StampedPose& p, double sigma_m, bool degraded) {
  // a sigma that is not a number is no certainty: the least certain there is
  if (!(sigma_m >= 0) || !std::isfinite(sigma_m)) sigma_m = std::numeric_limits<float>::max();
  const bool had = !poses_.empty();
  const int64_t prev = poses_.newestStamp();
  if (!poses_.push(p)) return false;
  const bool uncertain = degraded || sigma_m > 0;
  // records are kept only while an uncertain pose is among them; the first
  // one gets the certain pose before it, so older samples keep their weight
  if (uncertain && quality_.empty() && had) quality_.push_back({prev, 0.0f, false});
  if (uncertain || !quality_.empty()) {
    quality_.push_back({p.stamp_ns, static_cast<float>(sigma_m), degraded});
    uncertain_records_ += uncertain;
  }
  while (quality_.size() > std::max<size_t>(opt_.pose_capacity, 2)) {
    uncertain_records_ -= quality_.front().degraded || quality_.front().sigma_m > 0;
    quality_.pop_front();
  }
  if (uncertain_records_ == 0) quality_.clear();
  return true;
}

double LocalPipeline::poseWeight(double sigma_m, bool degraded) const {
  switch (opt_.pose_uncertainty) {
    case PoseUncertainty::kIgnore:
      return 1;
    case PoseUncertainty::kSkipDegraded:
      return degraded ? 0 : 1;
    case PoseUncertainty::kWeight:
      if (!(sigma_m > 0)) return degraded ? 0 : 1;  // DEGRADED with no sigma: as uncertain as it gets
      if (sigma_m > opt_.max_position_sigma_m) return 0;
      const double r = opt_.local_map.cell_size_m / (2 * sigma_m);
      return std::min(1.0, r * r);
  }
  return 1;
}

// The weight at a sample's stamp: the less certain of the two poses around it.
double LocalPipeline::weightAt(int64_t t) const {
  if (quality_.empty()) return 1;
  auto it = std::lower_bound(quality_.begin(), quality_.end(), t,
                             [](const PoseQuality& q, int64_t v) { return q.stamp_ns < v; });
  double w = 1;
  if (it != quality_.end()) w = std::min(w, poseWeight(it->sigma_m, it->degraded));
  if (it != quality_.begin()) {
    --it;
    w = std::min(w, poseWeight(it->sigma_m, it->degraded));
  }
  return w;
}

bool LocalPipeline::posesCover(int64_t t_ns) const {
  return !poses_.empty() && t_ns <= poses_.newestStamp() + static_cast<int64_t>(opt_.max_extrapolation_ms * 1e6);
}

void LocalPipeline::follow(const Vec3& p, const BoxSink& evicted) {
  boxes_.clear();
  map_.follow(
      p,
      [&](const Box& b, int32_t v, bool changed) {
        if (opt_.snapshot_changed_only && !changed) return;  // the global map has it already
        boxes_.push_back({b, v});
      },
      seed_);
  if (opt_.hand_on_evicted && evicted && !boxes_.empty()) evicted(boxes_);
}

void LocalPipeline::handOnWindow(const BoxSink& window, bool changed_only) {
  if (opt_.verify_prior) verifier_.check(map_, events_);  // before the changed marks are cleared
  boxes_.clear();
  if (opt_.window_cells == WindowCells::kEveryCell) {
    // appendix C.16: every cell, in the thesis' loop order, its corner the window's corner plus whole cells
    const Idx3 d = map_.options().dims;
    for (int i = 0; i < d[0]; ++i)
      for (int j = 0; j < d[1]; ++j)
        for (int k = 0; k < d[2]; ++k) boxes_.push_back({map_.cellBox({i, j, k}), map_.at({i, j, k})});
  } else {
    for (const auto& b : map_.conglomerate(opt_.conglomerate_tolerance, true, changed_only))
      boxes_.push_back({map_.toWorld(b), b.value});
  }
  map_.clearChanged();
  if (window) window(boxes_);
}

BatchCounts LocalPipeline::integrate(std::span<const TimedSample> samples, const Pose& mount,
                                     const SensorLimits& limits, const BoxSink& evicted, const BoxSink& window) {
  BatchCounts c;
  const int64_t extrap = static_cast<int64_t>(opt_.max_extrapolation_ms * 1e6);
  const int64_t gap = static_cast<int64_t>(opt_.max_pose_gap_ms * 1e6);
  samples_.clear();
  double weight = 1;
  for (const auto& s : samples) {
    const auto body = poses_.at(s.stamp_ns, extrap, gap);
    if (!body) {
      ++c.no_pose;
      continue;
    }
    const double w = weightAt(s.stamp_ns);
    if (w <= 0) {
      ++c.uncertain_pose;
      continue;
    }
    weight = std::min(weight, w);
    SensorSample x;
    x.sensor_pose = body->compose(mount);
    if (opt_.beam_rotation == BeamRotation::kThesis) {
      // C.9: beam = Rz(azimuth) R_mount R_body e_x (an elevation, which the thesis' scanner has not, as a
      // pitch in the same world-axis rotation); the sensor at body + R_body offset, as C.5 has it. The
      // orientation is any one that turns the sensor-frame beam (az, el) into that beam, so the field-of-view
      // checks still see the sample's own angles.
      const Vec3 thesis_beam = rotationFromRpy(0, -s.elevation_rad, s.azimuth_rad) *
                               (mount.orientation.toRotationMatrix() * (body->orientation * Vec3::UnitX()));
      const double ce = std::cos(s.elevation_rad);
      const Vec3 beam_sensor(ce * std::cos(s.azimuth_rad), ce * std::sin(s.azimuth_rad), std::sin(s.elevation_rad));
      x.sensor_pose.orientation = Quat::FromTwoVectors(beam_sensor, thesis_beam);
    }
    x.azimuth_rad = s.azimuth_rad;
    x.elevation_rad = s.elevation_rad;
    x.range_m = s.range_m;
    x.no_return = s.no_return;
    samples_.push_back(x);
  }
  if (samples_.empty()) return c;
  follow(samples_.back().sensor_pose.position, evicted);
  results_.assign(samples_.size(), SampleResult::kHit);
  c.weight = weight;
  map_.setTime(static_cast<double>(samples.back().stamp_ns) * 1e-9);  // the clock end points are confirmed on
  map_.setWeight(weight);
  map_.integrate(samples_, limits, results_);
  map_.setWeight(1);
  for (auto r : results_) ++c.by_result[static_cast<size_t>(r)];
  if (++updates_ % static_cast<uint64_t>(opt_.update_rate) == 0) {
    handOnWindow(window, opt_.snapshot_changed_only);
    c.window_handed_on = true;
  }
  return c;
}

BatchCounts LocalPipeline::integrateRays(std::span<const WorldRay> rays, const Vec3& sensor_position,
                                         const BoxSink& evicted, const BoxSink& window, double t_s) {
  BatchCounts c;
  if (rays.empty()) return c;
  follow(sensor_position, evicted);
  map_.setTime(t_s);  // (NaN: ignored)
  map_.beginBatch();
  map_.insertSegments(rays);
  map_.endBatch();
  c.by_result[static_cast<size_t>(SampleResult::kHit)] = rays.size();
  if (++updates_ % static_cast<uint64_t>(opt_.update_rate) == 0) {
    handOnWindow(window, opt_.snapshot_changed_only);
    c.window_handed_on = true;
  }
  return c;
}

void LocalPipeline::finish(const BoxSink& window) {
  // Add mode (the thesis) re-sends the whole window at every update: nothing
  // is outstanding. Set mode: the cells changed since the last update.
  if (opt_.snapshot_changed_only && map_.placed()) handOnWindow(window, true);
}

// ---- global stage ----------------------------------------------------------

GlobalPipeline::GlobalPipeline(const GlobalStageOptions& o) : opt_(o), tree_(o.tree) {
  if (opt_.conglomerate_every < 1) opt_.conglomerate_every = 1;
}

size_t GlobalPipeline::apply(std::span<const ValuedBox> boxes) {
  const size_t ok = tree_.addBoxes(boxes);
  stats_.bad_boxes += boxes.size() - ok;
  stats_.boxes += ok;
  return ok;
}

size_t GlobalPipeline::applyEvicted(std::span<const ValuedBox> boxes) {
  if (!opt_.apply_evicted || opt_.tree.add_mode == AddMode::kAdd) return 0;
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = apply(boxes);
  ++stats_.evictions;
  stats_.cpu_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return n;
}

size_t GlobalPipeline::applyWindow(std::span<const ValuedBox> boxes) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = apply(boxes);
  if (++stats_.windows % static_cast<uint64_t>(opt_.conglomerate_every) == 0) stats_.merges += tree_.conglomerate();
  stats_.cpu_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return n;
}

size_t GlobalPipeline::applyFinal(std::span<const ValuedBox> boxes) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = apply(boxes);
  stats_.cpu_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return n;
}

size_t GlobalPipeline::conglomerate() {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t m = tree_.conglomerate();
  stats_.merges += m;
  stats_.cpu_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

// ---- both ------------------------------------------------------------------

VehicleMapper::VehicleMapper(const LocalStageOptions& local, const GlobalStageOptions& global)
    : local_(local), global_(global) {
  evicted_ = [this](std::span<const ValuedBox> b) { global_.applyEvicted(b); };
  window_ = [this](std::span<const ValuedBox> b) { global_.applyWindow(b); };
}

BatchCounts VehicleMapper::integrate(std::span<const TimedSample> samples, const Pose& mount,
                                     const SensorLimits& limits) {
  return local_.integrate(samples, mount, limits, evicted_, window_);
}

BatchCounts VehicleMapper::integrateRays(std::span<const WorldRay> rays, const Vec3& sensor_position, double t_s) {
  return local_.integrateRays(rays, sensor_position, evicted_, window_, t_s);
}

void VehicleMapper::finish() {
  local_.finish([this](std::span<const ValuedBox> b) { global_.applyFinal(b); });
  global_.conglomerate();
}

}  // namespace helimap::core

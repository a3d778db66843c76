#include "helimap/core/geometry.hpp"

#include <algorithm>

namespace helimap::core {

std::optional<Pose> interpolate(const StampedPose& a, const StampedPose& b, int64_t t_ns,
                                int64_t max_extrapolation_ns) {
  if (t_ns < a.stamp_ns - max_extrapolation_ns || t_ns > b.stamp_ns + max_extrapolation_ns) return std::nullopt;
  const int64_t span = b.stamp_ns - a.stamp_ns;
  const double s = span > 0 ? static_cast<double>(t_ns - a.stamp_ns) / static_cast<double>(span) : 0.0;
  Pose p;
  p.position = a.pose.position + s * (b.pose.position - a.pose.position);
  const double sc = std::clamp(s, 0.0, 1.0);
  // slerp takes the short arc (yaw wrapping at ±pi is handled by the quaternions).
  p.orientation = a.pose.orientation.slerp(sc, b.pose.orientation);
  return p;
}

bool PoseBuffer::push(const StampedPose& p) {
  if (!p.pose.position.allFinite() || !p.pose.orientation.coeffs().allFinite()) return false;
  if (!poses_.empty() && p.stamp_ns <= poses_.back().stamp_ns) return false;
  if (poses_.size() >= capacity_) poses_.erase(poses_.begin(), poses_.begin() + capacity_ / 4);
  poses_.push_back(p);
  return true;
}

std::optional<Pose> PoseBuffer::at(int64_t t_ns, int64_t max_extrapolation_ns, int64_t max_gap_ns) const {
  if (poses_.empty()) return std::nullopt;
  if (poses_.size() == 1) {
    if (std::llabs(t_ns - poses_[0].stamp_ns) <= max_extrapolation_ns) return poses_[0].pose;
    return std::nullopt;
  }
  if (t_ns < poses_.front().stamp_ns) return std::nullopt;
  if (t_ns >= poses_.back().stamp_ns) {
    return interpolate(poses_[poses_.size() - 2], poses_.back(), t_ns, max_extrapolation_ns);
  }
  auto it = std::upper_bound(poses_.begin(), poses_.end(), t_ns,
                             [](int64_t t, const StampedPose& p) { return t < p.stamp_ns; });
  if (it->stamp_ns - (it - 1)->stamp_ns > max_gap_ns) return std::nullopt;
  return interpolate(*(it - 1), *it, t_ns, 0);
}

}  // namespace helimap::core

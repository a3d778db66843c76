// Geometry shared by the core: vectors, boxes, rotations, stamped poses.
// Frames: world = NED (x north, y east, z down); body = FRD.
// body->NED = Rz(yaw) * Ry(pitch) * Rx(roll) (docs/conventions.md). Units: m, rad, ns.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

namespace helimap::core {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;
using Idx3 = std::array<int, 3>;

// An axis-aligned box, lo < hi componentwise (NED metres).
struct Box {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();
  [[nodiscard]] Vec3 size() const { return hi - lo; }
  [[nodiscard]] Vec3 center() const { return 0.5 * (lo + hi); }
  [[nodiscard]] double volume() const {
    const Vec3 s = size();
    return s.x() * s.y() * s.z();
  }
  [[nodiscard]] bool contains(const Vec3& p) const {
    return (p.array() >= lo.array()).all() && (p.array() < hi.array()).all();
  }
  [[nodiscard]] bool intersects(const Box& o) const {
    return (lo.array() < o.hi.array()).all() && (o.lo.array() < hi.array()).all();
  }
  [[nodiscard]] bool valid() const { return lo.allFinite() && hi.allFinite() && (lo.array() < hi.array()).all(); }
  // Squared distance from p to the box (0 inside).
  [[nodiscard]] double squaredDistance(const Vec3& p) const {
    const Vec3 d = (lo - p).cwiseMax(p - hi).cwiseMax(Vec3::Zero());
    return d.squaredNorm();
  }
};

// body->NED rotation from roll, pitch, yaw (rad).
inline Mat3 rotationFromRpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Vec3::UnitZ()) * Eigen::AngleAxisd(pitch, Vec3::UnitY()) *
          Eigen::AngleAxisd(roll, Vec3::UnitX()))
      .toRotationMatrix();
}

// Roll, pitch, yaw of a body->NED rotation (inverse of rotationFromRpy).
inline Vec3 rpyFromRotation(const Mat3& r) {
  const double pitch = std::asin(std::clamp(-r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {roll, pitch, yaw};
}

// A rigid pose: position in NED m and orientation body->NED.
struct Pose {
  Vec3 position = Vec3::Zero();
  Quat orientation = Quat::Identity();
  [[nodiscard]] Vec3 transform(const Vec3& p_body) const { return position + orientation * p_body; }
  [[nodiscard]] Pose compose(const Pose& child) const {
    return {transform(child.position), orientation * child.orientation};
  }
};

struct StampedPose {
  int64_t stamp_ns = 0;
  Pose pose;
};

// Interpolates between two stamped poses at t (linear position, slerp on the
// short arc for orientation). t may lie outside [a, b] by at most
// max_extrapolation_ns, else nullopt.
std::optional<Pose> interpolate(const StampedPose& a, const StampedPose& b, int64_t t_ns,
                                int64_t max_extrapolation_ns = 0);

// A time-ordered buffer of stamped poses with bounded length. Thread-unsafe.
class PoseBuffer {
 public:
  explicit PoseBuffer(size_t capacity = 4096) : capacity_(capacity) {}
  // Adds a pose; returns false (and ignores it) when it is not newer than the
  // last one or holds non-finite numbers.
  bool push(const StampedPose& p);
  // The pose at t_ns; nullopt when t is older than the buffer or newer than the
  // last pose by more than max_extrapolation_ns.
  // Bracketing poses more than max_gap_ns apart are not interpolated.
  [[nodiscard]] std::optional<Pose> at(int64_t t_ns, int64_t max_extrapolation_ns,
                                       int64_t max_gap_ns = INT64_MAX) const;
  [[nodiscard]] bool empty() const { return poses_.empty(); }
  [[nodiscard]] int64_t newestStamp() const { return poses_.empty() ? 0 : poses_.back().stamp_ns; }
  [[nodiscard]] size_t size() const { return poses_.size(); }
  void clear() { poses_.clear(); }

 private:
  size_t capacity_;
  std::vector<StampedPose> poses_;  // ring would be cheaper; sizes are small
};

}  // namespace helimap::core

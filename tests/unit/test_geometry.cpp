#include "helimap/core/geometry.hpp"

#include <catch2/catch.hpp>

using namespace helimap::core;

TEST_CASE("rotationFromRpy is body->NED = Rz(yaw) Ry(pitch) Rx(roll)", "[unit][geometry]") {
  const Mat3 r = rotationFromRpy(0, 0, M_PI / 2);
  CHECK((r * Vec3::UnitX()).isApprox(Vec3::UnitY(), 1e-12));  // nose east at yaw 90°
  const Mat3 p = rotationFromRpy(0, 0.3, 0);
  CHECK((p * Vec3::UnitX()).z() < 0);  // pitch up: nose goes up (negative down)
  const Vec3 rpy = rpyFromRotation(rotationFromRpy(0.1, -0.2, 2.9));
  CHECK(rpy.isApprox(Vec3(0.1, -0.2, 2.9), 1e-12));
}

TEST_CASE("pose buffer interpolates per sample, across the yaw wrap, and never extrapolates past the limit",
          "[unit][geometry]") {
  PoseBuffer b;
  StampedPose a{0, {Vec3(0, 0, -10), Quat(rotationFromRpy(0, 0, M_PI - 0.1))}};
  StampedPose c{100'000'000, {Vec3(1.5, 0, -10), Quat(rotationFromRpy(0, 0, -M_PI + 0.1))}};
  REQUIRE(b.push(a));
  REQUIRE(b.push(c));
  CHECK_FALSE(b.push(c));  // not newer
  const auto mid = b.at(50'000'000, 0);
  REQUIRE(mid);
  CHECK(mid->position.x() == Approx(0.75));
  // short arc through ±pi: the midpoint faces south (yaw pi), not north
  CHECK(std::abs(std::abs(rpyFromRotation(mid->orientation.toRotationMatrix()).z()) - M_PI) < 1e-9);
  CHECK_FALSE(b.at(-1, 0));
  CHECK(b.at(110'000'000, 20'000'000));
  CHECK_FALSE(b.at(130'000'000, 20'000'000));
  StampedPose bad{200'000'000, {Vec3(std::nan(""), 0, 0), Quat::Identity()}};
  CHECK_FALSE(b.push(bad));
}

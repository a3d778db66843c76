#include "helimap/core/flight.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace helimap::core {

void FlightPlan::validate() const {
  // a site is at most 1000 km across; beyond it a flight is a mistake (and a cost: docs/formats.md)
  constexpr double kFar = 1e6;
  if (!start.allFinite() || start.cwiseAbs().maxCoeff() > kFar)
    throw std::invalid_argument("flight plan: start must be finite and within 1000 km");
  if (!(max_accel_mps2 > 0 && max_accel_mps2 <= 100))
    throw std::invalid_argument("flight plan: max_accel_mps2 must be in (0, 100]");
  if (!(max_yaw_rate_rps > 0 && max_yaw_rate_rps <= 100))
    throw std::invalid_argument("flight plan: max_yaw_rate must be in (0, 100] rad/s");
  if (!(std::abs(start_yaw_rad) <= 20 * M_PI))
    throw std::invalid_argument("flight plan: start_yaw must be finite and within +-3600 degrees");
  for (size_t i = 0; i < steps.size(); ++i) {
    const auto& s = steps[i];
    const std::string at = "flight plan: step " + std::to_string(i) + ": ";
    if (!s.target.allFinite() || !s.center.allFinite()) throw std::invalid_argument(at + "non-finite position");
    if (s.target.cwiseAbs().maxCoeff() > kFar || s.center.cwiseAbs().maxCoeff() > kFar)
      throw std::invalid_argument(at + "a position more than 1000 km out");
    if (s.kind != FlightStep::Kind::kHover && !(s.speed_mps > 0 && s.speed_mps < 100))
      throw std::invalid_argument(at + "speed_mps must be in (0, 100)");
    if (s.kind == FlightStep::Kind::kHover && !(s.duration_s >= 0 && s.duration_s <= 1e6))
      throw std::invalid_argument(at + "duration_s must be in [0, 1e6]");
    if (s.kind == FlightStep::Kind::kOrbit && !(s.radius_m > 0 && s.radius_m <= 1e5 && s.turns > 0 && s.turns <= 1000))
      throw std::invalid_argument(at + "orbit needs radius_m in (0, 1e5] and turns in (0, 1000]");
  }
}

namespace {
struct Leg {
  Vec3 target;
  double speed;
  double hold_s;  // hover after arriving
  bool stop;      // come to rest at the target
};

// ends (may be null): where each step ends, one per step
std::vector<Leg> legs(const FlightPlan& p, std::vector<Vec3>* ends = nullptr) {
  std::vector<Leg> out;
  Vec3 cur = p.start;
  for (const auto& s : p.steps) {
    switch (s.kind) {
      case FlightStep::Kind::kTakeoff:
        cur = Vec3(cur.x(), cur.y(), s.target.z());
        out.push_back({cur, s.speed_mps, 0, true});
        break;
      case FlightStep::Kind::kWaypoint:
        cur = s.target;
        out.push_back({cur, s.speed_mps, 0, false});
        break;
      case FlightStep::Kind::kHover:
        if (out.empty()) out.push_back({cur, 1.0, 0, true});
        out.back().hold_s += s.duration_s;
        out.back().stop = true;
        break;
      case FlightStep::Kind::kOrbit: {
        const double z = cur.z();
        const double a0 = std::atan2(cur.y() - s.center.y(), cur.x() - s.center.x());
        const int n = std::max(8, static_cast<int>(36 * s.turns));
        for (int i = 0; i <= n; ++i) {
          const double a = a0 + (s.clockwise ? 1 : -1) * 2 * M_PI * s.turns * i / n;
          cur = Vec3(s.center.x() + s.radius_m * std::cos(a), s.center.y() + s.radius_m * std::sin(a), z);
          out.push_back({cur, s.speed_mps, 0, false});
        }
        break;
      }
      case FlightStep::Kind::kLand:
        cur = Vec3(cur.x(), cur.y(), p.start.z());
        out.push_back({cur, s.speed_mps, 0, true});
        break;
    }
    if (ends) ends->push_back(cur);
  }
  if (!out.empty()) out.back().stop = true;
  return out;
}
}  // namespace

std::vector<Vec3> stepEnds(const FlightPlan& plan) {
  std::vector<Vec3> ends;
  legs(plan, &ends);
  return ends;
}

namespace {

// into [-pi, pi] in constant time (a loop of 2 pi steps spun for ever on a start yaw of 5e80
// degrees: found by fuzzing, docs/reliability.md)
double wrapAngle(double a) {
  return std::remainder(a, 2 * M_PI);
}
}  // namespace

std::vector<NavSample> simulateFlight(const FlightPlan& plan, double rate_hz, double max_duration_s) {
  plan.validate();
  if (!(rate_hz > 0)) throw std::invalid_argument("flight: rate_hz must be > 0");
  const auto L = legs(plan);
  const double dt = 1.0 / rate_hz;
  const double g = 9.81;
  Vec3 p = plan.start, v = Vec3::Zero(), a_prev = Vec3::Zero();
  double yaw = plan.start_yaw_rad;
  size_t leg = 0;
  double hold = -1;
  std::vector<NavSample> out;
  const auto n_max = static_cast<size_t>(max_duration_s * rate_hz);
  for (size_t k = 0; k <= n_max; ++k) {
    const double t = k * dt;
    Vec3 v_des = Vec3::Zero();
    bool done = leg >= L.size();
    if (!done) {
      const Leg& lg = L[leg];
      const Vec3 to = lg.target - p;
      const double dist = to.norm();
      const double arrive = lg.stop ? 0.3 : std::max(1.0, lg.speed * 0.6);
      if (dist < arrive && (!lg.stop || v.norm() < 0.5)) {
        if (hold < 0) hold = lg.hold_s;
        hold -= dt;
        if (hold <= 0) {
          ++leg;
          hold = -1;
        }
      } else {
        double sp = lg.speed;
        if (lg.stop) sp = std::min({sp, std::sqrt(plan.max_accel_mps2 * dist), 0.8 * dist});
        if (dist > 1e-9) v_des = to / dist * sp;
      }
      done = leg >= L.size();
    }
    // first-order velocity loop (well damped); the attitude follows a
    // low-passed copy of the acceleration (a disc cannot tilt instantly)
    Vec3 acc = (v_des - v) / 0.5;
    if (acc.norm() > plan.max_accel_mps2) acc *= plan.max_accel_mps2 / acc.norm();
    a_prev = a_prev + (acc - a_prev) * std::min(1.0, dt / 0.3);
    const double vh = std::hypot(v.x(), v.y());
    if (vh > 1.0) {
      const double want = std::atan2(v.y(), v.x());
      const double dy = std::clamp(wrapAngle(want - yaw), -plan.max_yaw_rate_rps * dt, plan.max_yaw_rate_rps * dt);
      yaw = wrapAngle(yaw + dy);
    }
    const double c = std::cos(yaw), s = std::sin(yaw);
    const double a_fwd = c * a_prev.x() + s * a_prev.y();
    const double a_lat = -s * a_prev.x() + c * a_prev.y();
    const double pitch = std::atan2(-a_fwd, g);
    const double roll = std::atan2(a_lat, g);
    NavSample ns;
    ns.stamp_ns = static_cast<int64_t>(std::llround(t * 1e9));
    ns.pose.position = p;
    ns.pose.orientation = Quat(rotationFromRpy(roll, pitch, yaw));
    ns.velocity = v;
    ns.degraded = false;
    out.push_back(ns);
    if (done && v.norm() < 0.05) break;
    v += acc * dt;
    p += v * dt;
    const double ground = std::isfinite(plan.ground_down) ? plan.ground_down : plan.start.z();
    if (p.z() > ground) {  // never below the ground it started on
      p.z() = ground;
      v.z() = std::min(0.0, v.z());
    }
  }
  return out;
}

std::vector<NavSample> addNavError(const std::vector<NavSample>& truth, const NavNoise& nz) {
  std::mt19937_64 rng(nz.seed);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::vector<NavSample> out;
  out.reserve(truth.size());
  Vec3 drift = Vec3::Zero();
  double drift_var = 0;  // per horizontal axis, m^2: what the estimate knows of its own drift
  int64_t last = truth.empty() ? 0 : truth.front().stamp_ns;
  for (const auto& s : truth) {
    const double t = s.stamp_ns * 1e-9;
    const double dt = (s.stamp_ns - last) * 1e-9;
    last = s.stamp_ns;
    bool dropout = false;
    for (const auto& d : nz.gps_dropouts)
      if (t >= d.start_s && t < d.start_s + d.duration_s) dropout = true;
    if (dropout) {
      drift += nz.drift_rate_mps * std::sqrt(std::max(dt, 0.0)) * Vec3(n01(rng), n01(rng), 0.2 * n01(rng));
      drift_var += nz.drift_rate_mps * nz.drift_rate_mps * std::max(dt, 0.0);
    } else {
      const double k = std::max(0.0, 1.0 - dt / 2.0);  // GPS back: the filter pulls the estimate in
      drift *= k;
      drift_var *= k * k;
    }
    NavSample e = s;
    e.pose.position += drift + nz.position_sigma_m * Vec3(n01(rng), n01(rng), n01(rng));
    const Vec3 da = nz.attitude_sigma_rad * Vec3(n01(rng), n01(rng), n01(rng));
    e.pose.orientation = (s.pose.orientation * Quat(rotationFromRpy(da.x(), da.y(), da.z()))).normalized();
    e.degraded = dropout;
    e.position_sigma_m = std::sqrt(nz.position_sigma_m * nz.position_sigma_m + drift_var);
    out.push_back(e);
  }
  return out;
}

std::vector<NavSample> spliceRoute(const std::vector<NavSample>& traj, int64_t t_ns, const std::vector<Vec3>& waypoints,
                                   double speed_mps, const FlightPlan& base, double rate_hz, double hover_s) {
  if (traj.empty() || waypoints.empty()) return traj;
  size_t i = 0;
  while (i + 1 < traj.size() && traj[i + 1].stamp_ns <= t_ns) ++i;
  const NavSample& at = traj[i];
  FlightPlan p;
  p.start = at.pose.position;
  const Vec3 fwd = at.pose.orientation * Vec3(1, 0, 0);
  p.start_yaw_rad = std::atan2(fwd.y(), fwd.x());
  p.max_accel_mps2 = base.max_accel_mps2;
  p.max_yaw_rate_rps = base.max_yaw_rate_rps;
  p.ground_down = std::isfinite(base.ground_down) ? base.ground_down : base.start.z();  // in the air: the same ground
  for (const auto& w : waypoints) {
    FlightStep st;
    st.kind = FlightStep::Kind::kWaypoint;
    st.target = w;
    st.speed_mps = speed_mps;
    p.steps.push_back(st);
  }
  FlightStep h;
  h.kind = FlightStep::Kind::kHover;
  h.duration_s = hover_s;
  p.steps.push_back(h);
  std::vector<NavSample> out(traj.begin(), traj.begin() + static_cast<long>(i) + 1);
  const auto tail = simulateFlight(p, rate_hz, hover_s + 3600);
  for (size_t k = 1; k < tail.size(); ++k) {
    NavSample s = tail[k];
    s.stamp_ns += at.stamp_ns;
    out.push_back(s);
  }
  return out;
}

}  // namespace helimap::core

#include "helimap/nav_source/nav_source.hpp"

#include <algorithm>

#include "helimap/config/core_options.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

namespace helimap::nav_source {

void describe(config::Schema& s, Options& o) {
  s.choice("source", o.source, "where the poses come from",
           {{"sim", Options::Source::kSim}, {"log", Options::Source::kLog}});
  s.field("flight_plan", o.flight_plan, "flight plan YAML (source: sim)");
  s.field("nav_log", o.nav_log, "nav.csv t,north,east,down,roll,pitch,yaw (source: log)");
  s.field("log_t0_s", o.log_t0_s, "mission time of t = 0 in the log", {-1e9, 1e9});
  s.field("rate_hz", o.rate_hz, "simulated nav rate", {1, 10000});
  s.field("paced", o.paced, "publish on the mission clock (false: as fast as possible)");
  s.field("start_delay_s", o.start_delay_s, "flight t=0 at this mission time", {0, 1e6});
  s.field("max_jump_m", o.max_jump_m, "reject a position step larger than this", {0.001, 1e6});
  s.field("max_speed_mps", o.max_speed_mps, "reject a step implying more than this speed", {0.1, 1e6});
  s.field("linger_s", o.linger_s, "stay alive this long after the last pose", {0, 3600});
  s.field("exit_at_end", o.exit_at_end, "exit 0 after the last pose (and the linger)");
  s.field("follow_route", o.follow_route, "sim: fly the vehicle's Route (helimap/route) from its start time on");
  s.field("fuse_fixes", o.fuse_fixes,
          "fuse position fixes from the map (helimap/position_fix) into the estimate while it is DEGRADED");
  s.section("fusion", [&](config::Schema& f) { config::describe(f, o.fusion); });
}

NavSource::NavSource(runtime::Context ctx, Options o) : Component(std::move(ctx)), opt_(std::move(o)) {}

void NavSource::configure(dds::Executor& exec) {
  if (opt_.source == Options::Source::kSim) {
    if (opt_.flight_plan.empty()) throw config::ConfigError("nav_source: flight_plan is required with source: sim");
    const auto f = config::loadFlightPlan(opt_.flight_plan);
    const auto truth = core::simulateFlight(f.plan, opt_.rate_hz);
    samples_ = core::addNavError(truth, f.noise);
    truth_ = truth;
    plan_ = f.plan;
    noise_ = f.noise;
    const int64_t delay = static_cast<int64_t>(opt_.start_delay_s * 1e9);
    for (auto& s : samples_) s.stamp_ns += delay;
  } else {
    std::ifstream in(opt_.nav_log);
    if (!in) throw config::ConfigError("nav_source: cannot open nav_log '" + opt_.nav_log + "'");
    std::stringstream ss;
    ss << in.rdbuf();
    const NavLog log = parseNavLog(ss.str(), opt_.nav_log);
    for (const auto& e : log.errors) {
      ctx_.log.warn(e);
      health_.reject("bad_row");
    }
    if (log.rows.empty()) throw config::ConfigError("nav_source: " + opt_.nav_log + " holds no valid pose");
    for (const auto& r : log.rows) {
      if (r.quality == 2) {  // invalid: never published as a pose
        health_.reject("invalid_row");
        continue;
      }
      core::NavSample s{};
      s.degraded = r.quality == 1;
      s.position_sigma_m = r.position_sigma_m;
      s.stamp_ns = static_cast<int64_t>(std::llround((r.t + opt_.log_t0_s) * 1e9));
      s.pose.position = core::Vec3(r.n, r.e, r.d);
      s.pose.orientation = core::Quat(core::rotationFromRpy(r.roll, r.pitch, r.yaw));
      s.velocity = core::Vec3::Zero();
      samples_.push_back(s);
    }
  }
  const auto qos = dds::profiles::nav();
  dds::Qos wq = qos;
  wq.deadline(std::chrono::milliseconds(200));
  writer_ = std::make_unique<dds::Publication<helimap_msg_NavState>>(ctx_.participant, dds::topics::kNavState, qos, wq);
  // paced: a pose goes out within 5 ms of mission time after its stamp, at any mission speed (at 10x
  // a 5 ms real tick would hand the local mapper poses in 50 ms bursts: scans extrapolated 25 ms on average)
  // (a poll bound only: after each tick the clock is set to the next pose's stamp, so a pose goes out
  // at its stamp and the executor wakes once per pose)
  exec_ = &exec;
  timer_ = exec.every(opt_.paced ? runtime::toReal(std::chrono::milliseconds(5)) : std::chrono::milliseconds(1),
                      [this] { tick(); });
  if (opt_.fuse_fixes) {
    try {
      opt_.fusion.validate();
    } catch (const std::invalid_argument& e) {
      throw config::ConfigError(std::string("nav_source: fusion: ") + e.what());
    }
    fusion_ = std::make_unique<core::FixFusion>(opt_.fusion);
    fix_reader_ = std::make_unique<dds::Subscription<helimap_msg_PositionFix>>(
        ctx_.participant, dds::topics::kPositionFix, dds::profiles::positionFix());
    exec.add(*fix_reader_, {[this] { onFix(); }, nullptr, nullptr});
  }
  if (opt_.follow_route && opt_.source == Options::Source::kSim) {
    route_reader_ = std::make_unique<dds::Subscription<helimap_msg_Route>>(ctx_.participant, dds::topics::kRoute,
                                                                           dds::profiles::route());
    exec.add(*route_reader_, {[this] { onRoute(); }, nullptr, nullptr});
  }
}

void NavSource::onRoute() {
  route_reader_->take([&](const helimap_msg_Route& r, const dds_sample_info_t&) {
    if (r.vehicle_id != ctx_.vehicle_id || r.seq <= route_seq_) return;
    const auto route = live::routeFromWire(r);
    if (!route) {
      health_.reject("bad_route");
      return;
    }
    const auto& wp = route->waypoints;
    route_seq_ = r.seq;
    const int64_t delay = static_cast<int64_t>(opt_.start_delay_s * 1e9);
    // the same splice as the simulated laser's: the same trajectory in both
    truth_ = core::spliceRoute(truth_, r.start_stamp_ns - delay, wp, r.speed_mps, plan_, opt_.rate_hz, r.hover_s);
    auto est = core::addNavError(truth_, noise_);
    for (auto& s : est) s.stamp_ns += delay;
    // keep what was published; the rest comes from the new trajectory
    const int64_t last = next_ > 0 ? samples_[next_ - 1].stamp_ns : -1;
    samples_.resize(next_);
    for (const auto& s : est)
      if (s.stamp_ns > last) samples_.push_back(s);
    end_seen_ns_ = -1;
    scheduleNext();
    health_.count("routes");
    ctx_.log.info("route " + std::to_string(r.seq) + ": " + std::to_string(wp.size()) +
                  " waypoints from t=" + std::to_string(r.start_stamp_ns * 1e-9));
  });
}

// A fix of this vehicle: fused when it is whole (FIX_OK) or partial (FIX_DEGENERATE: along the directions
// it knows); every other status, and every refusal of the filter, is counted.
void NavSource::onFix() {
  fix_reader_->take([&](const helimap_msg_PositionFix& f, const dds_sample_info_t&) {
    if (f.vehicle_id != ctx_.vehicle_id) return;
    health_.count("fixes_in");
    if (f.status != helimap_msg_FIX_OK && f.status != helimap_msg_FIX_DEGENERATE) {
      health_.count("fixes_without_position");
      return;
    }
    core::Mat3 cov;
    const float* c = f.covariance_m2;
    cov << c[0], c[1], c[2], c[1], c[3], c[4], c[2], c[4], c[5];
    const core::Vec3 off(f.offset_ned_m[0], f.offset_ned_m[1], f.offset_ned_m[2]);
    const core::FuseResult r = fusion_->fuse(f.stamp_ns, off, cov);
    if (r == core::FuseResult::kFused) {
      health_.count("fixes_fused");
    } else {
      health_.reject(std::string(core::toString(r)));
      if (r == core::FuseResult::kGated)
        ctx_.log.throttled(runtime::LogLevel::kWarn, "fix_gated",
                           "a position fix far from the estimate refused (Mahalanobis gate)");
    }
  });
}

void NavSource::activate() {
  if (opt_.paced) {
    // skip what lies in the past (a late start) so we never burst stale poses
    const int64_t now = runtime::missionNowTrueNs();
    while (next_ + 1 < samples_.size() && samples_[next_ + 1].stamp_ns < now - 100'000'000) ++next_;
  }
}

void NavSource::tick() {
  // paced on the true mission clock and stamped on this process's: a clock fault a test injects
  // (runtime::ClockFault) moves the stamps of a flight that happens on time, as a nav computer's would
  const int64_t now = runtime::missionNowTrueNs();
  size_t published = 0;
  while (next_ < samples_.size() && (!opt_.paced || samples_[next_].stamp_ns <= now)) {
    const core::NavSample& s = samples_[next_++];
    health_.in();
    if (!s.pose.position.allFinite() || !s.pose.orientation.coeffs().allFinite()) {
      health_.reject("non_finite");
      continue;
    }
    if (have_last_) {
      const double step = (s.pose.position - last_.pose.position).norm();
      const double dt = (s.stamp_ns - last_.stamp_ns) * 1e-9;
      if (step > opt_.max_jump_m || (dt > 0 && step / dt > opt_.max_speed_mps)) {
        health_.reject("discontinuous");
        ctx_.log.throttled(
            runtime::LogLevel::kWarn, "jump",
            "rejected a discontinuous pose: " + std::to_string(step) + " m in " + std::to_string(dt) + " s");
        continue;
      }
    }
    helimap_msg_NavState m{};
    m.vehicle_id = ctx_.vehicle_id;
    m.stamp_ns = runtime::withClockFault(s.stamp_ns);
    const double raw_sigma = s.position_sigma_m > 0 ? s.position_sigma_m : (s.degraded ? 5.0 : 0.05);
    core::Vec3 position = s.pose.position;
    double sigma = raw_sigma;
    if (fusion_) {
      const auto c = fusion_->correct(s.stamp_ns, s.pose.position, raw_sigma, s.degraded);
      position = c.position;
      sigma = c.sigma_m;
      for (int i = 0; i < 3; ++i) m.fix_correction_ned_m[i] = fusion_->correction()[i];
    }
    for (int i = 0; i < 3; ++i) {
      m.position_ned_m[i] = position[i];
      m.velocity_ned_mps[i] = static_cast<float>(s.velocity[i]);
    }
    const core::Vec3 rpy = core::rpyFromRotation(s.pose.orientation.toRotationMatrix());
    for (int i = 0; i < 3; ++i) m.rpy_rad[i] = rpy[i];
    m.position_sigma_m = static_cast<float>(sigma);
    m.quality = s.degraded ? helimap_msg_NAV_QUALITY_DEGRADED : helimap_msg_NAV_QUALITY_GOOD;
    runtime::writeOrDrop(ctx_, health_, *writer_, m, "nav state");  // lost: the next pose follows at the nav rate
    health_.out();
    last_ = s;
    have_last_ = true;
    if (!opt_.paced && ++published >= 200) break;  // let the executor breathe
  }
  if (next_ >= samples_.size()) {
    if (end_seen_ns_ < 0) {
      end_seen_ns_ = now;
      ctx_.log.info("last pose published (" + std::to_string(health_.samplesOut()) + " poses)");
    }
    if (opt_.exit_at_end && now - end_seen_ns_ >= static_cast<int64_t>(opt_.linger_s * 1e9)) ctx_.request_exit(0);
  }
  scheduleNext();
}

void NavSource::scheduleNext() {
  // a mission clock that follows the launcher's steps has no fixed relation to the steady clock:
  // poll on the period there; unpaced (as fast as possible) polls too
  if (!exec_ || !opt_.paced || runtime::steppedTime() || next_ >= samples_.size()) return;
  // at most 1 s ahead: mission time follows the wall clock, so a long wait (a start delay) is looked
  // at again each second in case the clock was stepped meanwhile
  const int64_t ahead = std::clamp<int64_t>(samples_[next_].stamp_ns - runtime::missionNowTrueNs(), 0, 1'000'000'000);
  const auto when = std::chrono::steady_clock::now() + runtime::toReal(std::chrono::nanoseconds(ahead));
  exec_->reschedule(timer_, when);
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<NavSource, Options>(
      "nav_source", "helimap-nav-source",
      "Publishes the vehicle's NavState from a simulated flight or a recorded nav.csv.", true, &describe);
}

}  // namespace helimap::nav_source

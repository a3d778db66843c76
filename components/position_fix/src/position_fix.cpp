#include "helimap/position_fix/position_fix.hpp"

#include "helimap/config/core_options.hpp"
#include "helimap/config/schema.hpp"
#include "helimap/core/input_checks.hpp"
#include "helimap/io/map_files.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <cmath>
#include <stdexcept>

namespace helimap::position_fix {

void describe(config::Schema& s, Options& o) {
  s.choice("reference", o.reference,
           "the map registered against: the shared map as it stood when the nav was last GOOD, or a map file",
           {{"shared", Options::Reference::kShared}, {"file", Options::Reference::kFile}});
  s.field("prior_map", o.prior_map, "reference: file: a vehicle map or shared map (.hmap)");
  s.field("rate_hz", o.rate_hz, "fixes per second while the nav is DEGRADED", {0.01, 100});
  s.field("always", o.always, "fix while GOOD too (published, not fused: a check of the map and of the nav)");
  s.field("refresh_s", o.refresh_s, "reference shared, always: take the replica again this often while GOOD",
          {0.1, 3600});
  s.field("max_extrapolation_ms", o.max_extrapolation_ms, "never extrapolate a pose further", {0, 10000});
  s.field("pending_limit_s", o.pending_limit_s, "drop a batch that waited this long for its poses", {0.01, 600});
  s.section("fixer", [&](config::Schema& f) { config::describe(f, o.fixer); });
}

namespace {
core::PositionFixerOptions checked(const core::PositionFixerOptions& o) {
  try {
    o.validate();
  } catch (const std::invalid_argument& e) {
    throw config::ConfigError(std::string("position_fix: fixer: ") + e.what());
  }
  return o;
}
}  // namespace

PositionFix::PositionFix(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), opt_(std::move(o)), fixer_(checked(opt_.fixer)) {}

void PositionFix::configure(dds::Executor& exec) {
  auto& p = ctx_.participant;
  if (opt_.reference == Options::Reference::kFile) {
    if (opt_.prior_map.empty()) throw config::ConfigError("position_fix: reference: file needs prior_map");
    try {
      file_map_ = std::make_shared<const core::KdTree>(io::loadAnyMap(opt_.prior_map));
    } catch (const std::exception& e) {
      throw config::ConfigError(std::string("position_fix: prior_map: ") + e.what());
    }
    fixer_.setReference(file_map_, 0);
    ctx_.log.info("reference map " + opt_.prior_map + ": " + std::to_string(file_map_->leafCount()) + " leaves");
  } else {
    replica_ = std::make_unique<live::ReplicaClient>(p, exec);
  }
  nav_reader_ = std::make_unique<dds::Subscription<helimap_msg_NavState>>(p, dds::topics::kNavState,
                                                                          dds::profiles::nav(), dds::profiles::nav(64));
  scan_reader_ =
      std::make_unique<dds::Subscription<helimap_msg_ScanBatch>>(p, dds::topics::kScanBatch, dds::profiles::scan());
  fix_writer_ = std::make_unique<dds::Publication<helimap_msg_PositionFix>>(p, dds::topics::kPositionFix,
                                                                            dds::profiles::positionFix());
  exec.add(*nav_reader_, {[this] { onNav(); }, nullptr, nullptr});
  exec.add(*scan_reader_, {[this] { onScan(); }, nullptr, nullptr});
  exec.every(runtime::toRealSeconds(1.0 / opt_.rate_hz), [this] { tick(); });
}

// The shared map as it is now becomes the reference (a copy: the replica goes on changing).
void PositionFix::freeze() {
  if (!replica_ || !replica_->ready()) return;
  fixer_.setReference(std::make_shared<const core::KdTree>(replica_->replica().tree()), replica_->replica().version());
  frozen_at_ns_ = runtime::missionNowNs();
  health_.count("reference_taken");
}

void PositionFix::onNav() {
  nav_reader_->take([&](const helimap_msg_NavState& m, const dds_sample_info_t&) {
    if (m.vehicle_id != ctx_.vehicle_id) return;
    if (const std::string why = core::checkNav(m.stamp_ns, m.position_ned_m, m.rpy_rad, core::NavLimits{});
        !why.empty()) {
      health_.reject(why.substr(0, why.find(':')));
      ctx_.log.throttled(runtime::LogLevel::kWarn, "nav_check", "a NavState refused: " + why);
      return;
    }
    const core::Vec3 corr(m.fix_correction_ned_m[0], m.fix_correction_ned_m[1], m.fix_correction_ned_m[2]);
    if (!corr.allFinite() || corr.norm() > 1000) {
      health_.reject("bad_fix_correction");
      ctx_.log.throttled(runtime::LogLevel::kWarn, "fix_correction",
                         "a NavState with a non-finite or absurd fix_correction_ned_m refused");
      return;
    }
    if (m.quality == helimap_msg_NAV_QUALITY_INVALID) {
      health_.reject("invalid_nav");
      return;
    }
    if (m.quality != helimap_msg_NAV_QUALITY_GOOD && m.quality != helimap_msg_NAV_QUALITY_DEGRADED) {
      health_.reject("unknown_nav_quality");
      return;
    }
    core::StampedPose sp;
    sp.stamp_ns = m.stamp_ns;
    sp.pose.position = core::Vec3(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]) - corr;
    sp.pose.orientation = core::Quat(core::rotationFromRpy(m.rpy_rad[0], m.rpy_rad[1], m.rpy_rad[2]));
    if (!raw_poses_.push(sp)) {
      health_.reject("bad_nav");
      return;
    }
    const bool degraded = m.quality == helimap_msg_NAV_QUALITY_DEGRADED;
    // the dropout begins: the shared map as it stands now is what the fixes are made against, until it ends
    if (degraded && !degraded_) {
      if (!opt_.always) fixer_.clearPoints();  // a window left from an earlier dropout is not of this one
      dropout_start_ns_ = m.stamp_ns;
      freeze();
      ctx_.log.info("nav DEGRADED: position fixes from the map begin");
    }
    if (!degraded && degraded_) ctx_.log.info("nav GOOD again: position fixes stop");
    degraded_ = degraded;
    have_nav_ = true;
    correction_ = corr;
    health_.count("nav_in");
  });
  if (!pending_.empty()) processPending();
}

void PositionFix::onScan() {
  scan_reader_->take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
    if (b.vehicle_id != ctx_.vehicle_id) return;
    uint32_t max_slot = 0;
    if (const std::string why = live::checkScanBatch(b, max_slot); !why.empty()) {
      health_.reject(why.substr(0, why.find(':')), std::max<uint64_t>(1, b.samples._length));
      ctx_.log.throttled(runtime::LogLevel::kWarn, "scan_check", "a ScanBatch refused: " + why);
      return;
    }
    if (!degraded_ && !opt_.always) return;  // nothing to fix: keep no window
    Pending pb;
    pb.first_stamp_ns = b.first_stamp_ns;
    pb.period_ns = b.sample_period_ns;
    pb.last_stamp_ns = b.first_stamp_ns + static_cast<int64_t>(max_slot) * b.sample_period_ns;
    pb.received_ns = runtime::missionNowNs();
    pb.mount.position = core::Vec3(b.mount.offset_body_m[0], b.mount.offset_body_m[1], b.mount.offset_body_m[2]);
    pb.mount.orientation =
        core::Quat(core::rotationFromRpy(b.mount.rpy_rad[0], b.mount.rpy_rad[1], b.mount.rpy_rad[2]));
    const auto v = dds::view<helimap_msg_ScanSample>(b.samples);
    pb.samples.assign(v.begin(), v.end());
    health_.in(pb.samples.size());
    pending_.push_back(std::move(pb));
  });
  processPending();
}

void PositionFix::processPending() {
  const int64_t extrap = static_cast<int64_t>(opt_.max_extrapolation_ms * 1e6);
  const int64_t limit = static_cast<int64_t>(opt_.pending_limit_s * 1e9);
  const int64_t now = runtime::missionNowNs();
  while (!pending_.empty()) {
    const Pending& p = pending_.front();
    if (raw_poses_.empty() || raw_poses_.newestStamp() + extrap < p.last_stamp_ns) {
      if (now - p.received_ns <= limit) break;  // its poses are on the way
      health_.reject("no_pose", p.samples.size());
      pending_.pop_front();
      continue;
    }
    for (const auto& s : p.samples) {
      if (s.status != helimap_msg_SAMPLE_HIT) continue;  // a miss says nothing of where the walls are
      if (!std::isfinite(s.azimuth_rad) || !std::isfinite(s.elevation_rad) || !std::isfinite(s.range_m) ||
          s.range_m <= 0) {
        health_.reject("sample_not_finite");
        continue;
      }
      const int64_t t = p.first_stamp_ns + static_cast<int64_t>(s.slot) * p.period_ns;
      // a sample taken before the dropout (a batch still on its way when the nav turned DEGRADED)
      // is not of this dropout's window: its pose was good, and a fix made of it would be stamped
      // before the dropout began
      if (!opt_.always && t < dropout_start_ns_) {
        health_.count("samples_before_dropout");
        continue;
      }
      const auto body = raw_poses_.at(t, extrap, 250'000'000);
      if (!body) {
        health_.reject("no_pose");
        continue;
      }
      if (!fixer_.addPoint(t, core::sampleEndPoint(*body, p.mount, s.azimuth_rad, s.elevation_rad, s.range_m)))
        health_.reject("late_sample");
    }
    pending_.pop_front();
  }
}

void PositionFix::tick() {
  if (!have_nav_ || (!degraded_ && !opt_.always)) return;
  // always, while GOOD: a fresh copy of the shared map now and then (during a dropout it stays frozen)
  if (!degraded_ && replica_ &&
      (frozen_at_ns_ < 0 || runtime::missionNowNs() - frozen_at_ns_ > static_cast<int64_t>(opt_.refresh_s * 1e9)))
    freeze();
  helimap_msg_PositionFix m{};
  m.vehicle_id = ctx_.vehicle_id;
  m.seq = ++seq_;
  const auto t0 = std::chrono::steady_clock::now();
  if (!fixer_.hasReference()) {
    m.status = helimap_msg_FIX_EMPTY_MAP;  // no shared map on board when the dropout began
    m.stamp_ns = raw_poses_.newestStamp();
    health_.count("fix_no_reference");
  } else {
    const auto fix = fixer_.fix(correction_);
    const core::FixResult& r = fix->result;
    m.stamp_ns = fix->stamp_ns != 0 ? fix->stamp_ns : raw_poses_.newestStamp();  // no end points yet: now
    m.status = static_cast<uint8_t>(r.status);
    for (int i = 0; i < 3; ++i) m.offset_ned_m[i] = r.offset[i];
    const int idx[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
    for (int k = 0; k < 6; ++k) m.covariance_m2[k] = static_cast<float>(r.covariance(idx[k][0], idx[k][1]));
    m.horizontal_sigma_m = static_cast<float>(r.horizontal_sigma_m);
    m.inlier_ratio = static_cast<float>(r.inlier_ratio);
    m.points = static_cast<uint32_t>(r.points);
    m.map_version = fixer_.referenceVersion();
    health_.count(std::string("fix_") + std::string(core::toString(r.status)));
    if (fix->field_rebuilt) health_.count("field_builds");
  }
  health_.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  runtime::writeOrDrop(ctx_, health_, *fix_writer_, m, "position fix");
  health_.out();
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<PositionFix, Options>(
      "position_fix", "helimap-position-fix",
      "Position fixes from the map while GPS is out: the laser's sweeps registered against the shared map.", true,
      &describe);
}

}  // namespace helimap::position_fix

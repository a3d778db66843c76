#include "helimap/local_mapper/local_mapper.hpp"

#include "helimap/runtime/mission_clock.hpp"
#include "helimap/tools/image.hpp"

#include <filesystem>
#include <fstream>

#include <cmath>

namespace helimap::local_mapper {

void describe(config::Schema& s, Options& o) {
  s.section("local_map", [&](config::Schema& l) { config::describe(l, o.local_map); });
  s.field("update_rate", o.update_rate, "publish a snapshot every N integrated batches", {1, 100000});
  s.field("conglomerate_tolerance", o.conglomerate_tolerance, "local conglomeration tolerance", {0, 1e9});
  s.field("publish_evicted", o.publish_evicted, "publish the cells leaving the grid");
  s.field("snapshot_changed_only", o.snapshot_changed_only, "snapshots carry only the cells changed since the last one");
  s.field("max_extrapolation_ms", o.max_extrapolation_ms, "never extrapolate a pose further", {0, 10000});
  s.field("max_pose_gap_ms", o.max_pose_gap_ms, "never interpolate across a larger nav gap", {1, 60000});
  s.field("nav_deadline_ms", o.nav_deadline_ms, "nav silence that stops integration", {10, 60000});
  s.field("pending_limit_s", o.pending_limit_s, "drop a batch that waited this long for poses", {0.01, 600});
  s.field("use_batch_range_limits", o.use_batch_range_limits, "take min/max range from each ScanBatch");
  s.section("limits", [&](config::Schema& l) { config::describe(l, o.limits); });
  s.field("frames_dir", o.frames_dir, "write a PNG of the local window here every frame_period_s (empty: none)");
  s.field("frame_period_s", o.frame_period_s, "period of the local-window pictures", {0.1, 3600});
}

void LocalMapper::deactivate() {
  char b[256];
  std::snprintf(b, sizeof b,
                "latency from a batch's last sample stamp to the local map: p50 %.1f ms, p99 %.1f ms (%llu batches); "
                "of which to arrival here: p50 %.1f ms, p99 %.1f ms",
                latency_us_.at(0.5) / 1000, latency_us_.at(0.99) / 1000, static_cast<unsigned long long>(latency_us_.count()),
                arrival_us_.at(0.5) / 1000, arrival_us_.at(0.99) / 1000);
  ctx_.log.info(b);
}

void LocalMapper::writeFrame() {
  if (!map_.placed()) return;
  try {
    std::filesystem::create_directories(opt_.frames_dir);
    char name[64];
    std::snprintf(name, sizeof name, "frame_%04d.png", frame_);
    char title[96];
    std::snprintf(title, sizeof title, "LOCAL MAP, HELI %u, T %.1f S", ctx_.vehicle_id, runtime::missionNowNs() * 1e-9);
    tools::renderLocalWindow(map_, title, 6).writePng(opt_.frames_dir + "/" + name);
    ++frame_;
    // a page that plays the frames (an animation without a GIF encoder)
    std::ofstream html(opt_.frames_dir + "/index.html");
    html << "<!doctype html><title>local map, heli " << ctx_.vehicle_id << "</title><body style='background:#fff'>"
         << "<img id=f src='frame_0000.png'><p id=n></p><script>let i=0;const n=" << frame_
         << ";setInterval(()=>{i=(i+1)%n;const s=String(i).padStart(4,'0');document.getElementById('f').src='frame_'+s+'.png';"
            "document.getElementById('n').textContent='frame '+i+' of '+n;},400);</script></body>\n";
  } catch (const std::exception& e) {
    ctx_.log.throttled(runtime::LogLevel::kWarn, "frame", std::string("cannot write a local-map frame: ") + e.what());
  }
}

LocalMapper::LocalMapper(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), opt_(std::move(o)), map_(opt_.local_map) {}

void LocalMapper::configure(dds::Executor& exec) {
  auto& p = ctx_.participant;
  const auto scan_qos = dds::profiles::scan();
  dds::Qos scan_rq = scan_qos;
  scan_rq.deadline(std::chrono::nanoseconds(DDS_INFINITY));
  scan_reader_ = std::make_unique<dds::Subscription<helimap_msg_ScanBatch>>(p, dds::topics::kScanBatch, scan_qos, scan_rq);
  const auto nav_qos = dds::profiles::nav();
  dds::Qos nav_rq = dds::profiles::nav(256);
  nav_rq.livelinessAutomatic(std::chrono::nanoseconds(DDS_INFINITY));
  nav_reader_ = std::make_unique<dds::Subscription<helimap_msg_NavState>>(p, dds::topics::kNavState, nav_qos, nav_rq);
  snap_writer_ = std::make_unique<dds::Publication<helimap_msg_LocalMapSnapshot>>(p, dds::topics::kLocalMap, dds::profiles::snapshot());

  // Our own vehicle's nav source: a liveliness loss of its writer, or no pose
  // of ours for nav_deadline_ms (checked every 10 ms), stops integration. The
  // DDS deadline status is per instance of every vehicle, so we keep our own.
  exec.add(*nav_reader_, {[this] { onNav(); },
                          [this](const dds::LivelinessChange& lc) {
                            if (lc.not_alive_count_change > 0 && nav_writer_ != 0 && lc.last_publication_handle == nav_writer_)
                              setNavLost(true, "nav source liveliness lost");
                          },
                          nullptr});
  exec.add(*scan_reader_, {[this] { onScan(); }, nullptr, nullptr});
  if (!opt_.frames_dir.empty())
    exec.every(std::chrono::milliseconds(static_cast<int64_t>(opt_.frame_period_s * 1000)), [this] { writeFrame(); });
  exec.every(std::chrono::milliseconds(10), [this] {
    if (!poses_.empty() && !nav_lost_ &&
        std::chrono::steady_clock::now() - last_nav_ > std::chrono::microseconds(static_cast<int64_t>(opt_.nav_deadline_ms * 1000)))
      setNavLost(true, "nav deadline missed (no pose for " + std::to_string(static_cast<int>(opt_.nav_deadline_ms)) + " ms)");
    processPending();
  });
}

void LocalMapper::setNavLost(bool lost, const std::string& why) {
  if (lost == nav_lost_) return;
  nav_lost_ = lost;
  if (lost) {
    ctx_.log.warn(why + ": scan integration stopped");
    health_.count("nav_lost_events");
    health_.status(1, why + ": integration stopped");
  } else {
    ctx_.log.info("nav poses back: integration resumed");
    health_.status(0, "ok");
  }
}

void LocalMapper::onNav() {
  nav_reader_->take([&](const helimap_msg_NavState& m, const dds_sample_info_t& info) {
    if (m.vehicle_id != ctx_.vehicle_id) return;
    nav_writer_ = info.publication_handle;
    last_nav_ = std::chrono::steady_clock::now();
    core::StampedPose sp;
    sp.stamp_ns = m.stamp_ns;
    sp.pose.position = core::Vec3(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
    sp.pose.orientation = core::Quat(core::rotationFromRpy(m.rpy_rad[0], m.rpy_rad[1], m.rpy_rad[2]));
    if (m.quality == helimap_msg_NAV_QUALITY_INVALID || !poses_.push(sp)) {
      health_.reject("bad_nav");
      return;
    }
    health_.count("nav_in");
    setNavLost(false, "");
  });
}

void LocalMapper::onScan() {
  scan_reader_->take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t&) {
    if (b.vehicle_id != ctx_.vehicle_id) return;
    Pending p;
    p.first_stamp_ns = b.first_stamp_ns;
    p.period_ns = b.sample_period_ns;
    p.min_range_m = b.min_range_m;
    p.max_range_m = b.max_range_m;
    p.mount.position = core::Vec3(b.mount.offset_body_m[0], b.mount.offset_body_m[1], b.mount.offset_body_m[2]);
    p.mount.orientation = core::Quat(core::rotationFromRpy(b.mount.rpy_rad[0], b.mount.rpy_rad[1], b.mount.rpy_rad[2]));
    const auto v = dds::view<helimap_msg_ScanSample>(b.samples);
    p.samples.assign(v.begin(), v.end());
    uint32_t max_slot = 0;
    for (const auto& s : p.samples) max_slot = std::max(max_slot, s.slot);
    p.last_stamp_ns = p.first_stamp_ns + static_cast<int64_t>(max_slot) * p.period_ns;
    p.received_ns = runtime::missionNowNs();
    arrival_us_.add((p.received_ns - p.last_stamp_ns) * 1e-3);
    health_.in(p.samples.size());
    if (b.rejected) health_.reject("driver_rejected", b.rejected);
    pending_.push_back(std::move(p));
  });
  processPending();
}

void LocalMapper::processPending() {
  const int64_t extrap = static_cast<int64_t>(opt_.max_extrapolation_ms * 1e6);
  const int64_t limit = static_cast<int64_t>(opt_.pending_limit_s * 1e9);
  const int64_t now = runtime::missionNowNs();
  health_.queueDepth(static_cast<uint32_t>(pending_.size()));
  while (!pending_.empty()) {
    Pending& p = pending_.front();
    const bool poses_cover = !poses_.empty() && p.last_stamp_ns <= poses_.newestStamp() + extrap;
    if (poses_cover && !nav_lost_) {
      const auto t0 = std::chrono::steady_clock::now();
      integrate(p);
      health_.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      pending_.pop_front();
      continue;
    }
    if (now - p.received_ns > limit) {
      health_.reject(nav_lost_ ? "nav_lost" : "no_pose", p.samples.size());
      ctx_.log.throttled(runtime::LogLevel::kWarn, "drop", "dropped a scan batch: no pose for its stamps");
      pending_.pop_front();
      continue;
    }
    break;  // wait for poses
  }
}

bool LocalMapper::integrate(const Pending& p) {
  const int64_t extrap = static_cast<int64_t>(opt_.max_extrapolation_ms * 1e6);
  const int64_t gap = static_cast<int64_t>(opt_.max_pose_gap_ms * 1e6);
  std::vector<core::SensorSample> samples;
  samples.reserve(p.samples.size());
  size_t no_pose = 0;
  for (const auto& s : p.samples) {
    const int64_t t = p.first_stamp_ns + static_cast<int64_t>(s.slot) * p.period_ns;
    const auto body = poses_.at(t, extrap, gap);
    if (!body) {
      ++no_pose;
      continue;
    }
    if (s.status != helimap_msg_SAMPLE_HIT && s.status != helimap_msg_SAMPLE_MISS) {
      health_.reject("status_rejected");
      continue;
    }
    core::SensorSample x;
    x.sensor_pose = body->compose(p.mount);
    x.azimuth_rad = s.azimuth_rad;
    x.elevation_rad = s.elevation_rad;
    x.range_m = s.range_m;
    x.no_return = s.status == helimap_msg_SAMPLE_MISS;
    samples.push_back(x);
  }
  if (no_pose) health_.reject("no_pose", no_pose);
  if (samples.empty()) return false;
  evicted_.clear();
  map_.follow(samples.back().sensor_pose.position, [&](const core::Box& b, int32_t v, bool changed) {
    if (opt_.snapshot_changed_only && !changed) return;  // the global map has it already
    helimap_msg_MapBox mb{};
    for (int i = 0; i < 3; ++i) {
      mb.lo_m[i] = static_cast<float>(b.lo[i]);
      mb.hi_m[i] = static_cast<float>(b.hi[i]);
    }
    mb.value = v;
    evicted_.push_back(mb);
  });
  if (opt_.publish_evicted && !evicted_.empty()) publishSnapshot(helimap_msg_SNAPSHOT_EVICTED, evicted_);
  core::SensorLimits lim = opt_.limits;
  if (opt_.use_batch_range_limits) {
    lim.min_range_m = p.min_range_m;
    lim.max_range_m = p.max_range_m;
  }
  std::vector<core::SampleResult> res(samples.size());
  map_.integrate(samples, lim, res);
  for (auto r : res) {
    switch (r) {
      case core::SampleResult::kHit: health_.count("hits"); break;
      case core::SampleResult::kMiss: health_.count("misses"); break;
      default: health_.reject(core::toString(r));
    }
  }
  health_.out(samples.size());
  latency_us_.add((runtime::missionNowNs() - p.last_stamp_ns) * 1e-3);
  if (latency_us_.count() % 20 == 0) {
    health_.set("latency_p50_us", static_cast<uint64_t>(latency_us_.at(0.5)));
    health_.set("latency_p99_us", static_cast<uint64_t>(latency_us_.at(0.99)));
  }
  if (++updates_ % static_cast<uint64_t>(opt_.update_rate) == 0) {
    const auto boxes = map_.conglomerate(opt_.conglomerate_tolerance, true, opt_.snapshot_changed_only);
    map_.clearChanged();
    std::vector<helimap_msg_MapBox> mb;
    mb.reserve(boxes.size());
    for (const auto& b : boxes) {
      const core::Box w = map_.toWorld(b);
      helimap_msg_MapBox x{};
      for (int i = 0; i < 3; ++i) {
        x.lo_m[i] = static_cast<float>(w.lo[i]);
        x.hi_m[i] = static_cast<float>(w.hi[i]);
      }
      x.value = b.value;
      mb.push_back(x);
    }
    publishSnapshot(helimap_msg_SNAPSHOT_WINDOW, mb);
  }
  health_.set("local_map_moves", map_.stats().moves);
  health_.set("cell_visits", map_.stats().cell_visits);
  return true;
}

void LocalMapper::publishSnapshot(uint8_t kind, const std::vector<helimap_msg_MapBox>& boxes) {
  helimap_msg_LocalMapSnapshot s{};
  s.vehicle_id = ctx_.vehicle_id;
  s.seq = ++snap_seq_;
  s.stamp_ns = runtime::missionNowNs();
  s.kind = kind;
  const core::Vec3 o = map_.origin();
  for (int i = 0; i < 3; ++i) {
    s.origin_ned_m[i] = o[i];
    s.dims[i] = static_cast<uint32_t>(opt_.local_map.dims[i]);
  }
  s.cell_size_m = static_cast<float>(opt_.local_map.cell_size_m);
  s.value_kind = opt_.local_map.rule == core::UpdateRule::kThesis ? 0 : 1;
  auto& v = const_cast<std::vector<helimap_msg_MapBox>&>(boxes);
  dds::borrow(s.boxes, v);
  snap_writer_->write(s);
  health_.count(kind == helimap_msg_SNAPSHOT_WINDOW ? "snapshots" : "eviction_snapshots");
}

}  // namespace helimap::local_mapper

#include "helimap/local_mapper/local_mapper.hpp"

#include "helimap/core/input_checks.hpp"

#include "helimap/core/map_codec.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/io/bt_reader.hpp"
#include "helimap/io/files.hpp"
#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <filesystem>

#include <cmath>

namespace helimap::local_mapper {

void describe(config::Schema& s, Options& o) {
  s.section("local_map", [&](config::Schema& l) { config::describe(l, o.local_map); });
  s.choice("beam_rotation", o.beam_rotation, "how a beam reaches the world (thesis: appendix C.9's order)",
           {{"body", core::BeamRotation::kBody}, {"thesis", core::BeamRotation::kThesis}});
  s.choice("window_cells", o.window_cells, "what a snapshot carries (every_cell: each cell, unknown too, C.16)",
           {{"boxes", core::WindowCells::kBoxes}, {"every_cell", core::WindowCells::kEveryCell}});
  s.field("update_rate", o.update_rate, "publish a snapshot every N integrated batches", {1, 100000});
  s.field("conglomerate_tolerance", o.conglomerate_tolerance, "local conglomeration tolerance", {0, 1e9});
  s.field("publish_evicted", o.publish_evicted, "publish the cells leaving the grid");
  s.field("snapshot_changed_only", o.snapshot_changed_only,
          "snapshots carry only the cells changed since the last one");
  s.field("max_extrapolation_ms", o.max_extrapolation_ms, "never extrapolate a pose further", {0, 10000});
  s.field("max_pose_gap_ms", o.max_pose_gap_ms, "never interpolate across a larger nav gap", {1, 60000});
  config::describePoseUncertainty(s, o.pose_uncertainty, o.max_position_sigma_m);
  s.field("nav_deadline_ms", o.nav_deadline_ms, "nav silence that stops integration", {10, 60000});
  s.field("pending_limit_s", o.pending_limit_s, "drop a batch that waited this long for poses", {0.01, 600});
  s.field("max_stamp_skew_ms", o.max_stamp_skew_ms,
          "refuse a NavState or ScanBatch stamped further than this from this process's clock on arrival (real "
          "ms; a clock stepped between processes); 0: off (unpaced replays)",
          {0, 3.6e6});
  s.field("use_batch_range_limits", o.use_batch_range_limits, "take min/max range from each ScanBatch");
  s.section("limits", [&](config::Schema& l) { config::describe(l, o.limits); });
  s.field("query_cpu_share", o.query_cpu_share,
          "share of a core one peer (a participant) may use for its map queries, averaged over 0.5 s; more are "
          "answered MAP_ERROR_BUSY (0: no limit)",
          {0, 1});
  s.field("frames_dir", o.frames_dir, "write a frame of the local window here every frame_period_s (empty: none)");
  s.field("frame_period_s", o.frame_period_s, "period of the local-window pictures", {0.1, 3600});
  s.choice("readback", o.readback, "what the window knows before its laser sees it (its prior layer, never exported)",
           {{"off", Options::Readback::kOff},
            {"shared", Options::Readback::kShared},
            {"prior", Options::Readback::kPrior},
            {"both", Options::Readback::kBoth}});
  s.field("prior_file", o.prior_file,
          "a saved map (.hmap) or an OctoMap file (.bt) read as the prior (readback prior or both)");
  s.field("verify_new_threshold", o.verify_new_threshold,
          "own evidence this high where the prior had no obstacle: a new obstacle", {1, 1e9});
  s.field("verify_vanished_threshold", o.verify_vanished_threshold,
          "own evidence this low where the prior had one: it vanished", {-1e9, -1});
}

void LocalMapper::deactivate() {
  // what the window changed since its last update reaches the global map
  pipeline_.finish(window_sink_);
  if (frame_writer_) {  // the frames taken are on disk before the process ends
    frame_writer_->flush();
    countFrameWrites();
  }
  char b[320];
  std::snprintf(b, sizeof b,
                "latency from each sample's stamp to the local map: p50 %.2f ms, p99 %.2f ms, max %.1f ms (%llu "
                "samples); from a batch's last sample: p50 %.2f ms, p99 %.2f ms (%llu batches), of which to arrival "
                "here: p50 %.2f ms, p99 %.2f ms",
                sample_latency_us_.at(0.5) / 1000, sample_latency_us_.at(0.99) / 1000, sample_latency_us_.max() / 1000,
                static_cast<unsigned long long>(sample_latency_us_.count()), latency_us_.at(0.5) / 1000,
                latency_us_.at(0.99) / 1000, static_cast<unsigned long long>(latency_us_.count()),
                arrival_us_.at(0.5) / 1000, arrival_us_.at(0.99) / 1000);
  ctx_.log.info(b);
  reportLatency();  // the figures as they end, for the launcher's summary (Diagnostics follows deactivate)
}

void LocalMapper::reportLatency() {
  runtime::reportPercentiles(health_, "latency", sample_latency_us_);
  runtime::reportHistogram(health_, "latency", sample_latency_us_);
  runtime::reportPercentiles(health_, "batch_latency", latency_us_);
}

// The window is captured here (a consistent copy) and written by frame_writer_'s thread.
void LocalMapper::writeFrame() {
  if (!frame_writer_) return;
  if (pipeline_.map().placed()) {
    try {
      char name[64];
      std::snprintf(name, sizeof name, "/frame_%04d.hwin", frame_);
      const auto f = core::captureWindow(pipeline_.map(), ctx_.vehicle_id, runtime::missionNowNs());
      frame_writer_->write(opt_.frames_dir + name, core::encodeWindowFrame(f));
      ++frame_;
    } catch (const std::exception& e) {
      ctx_.log.throttled(runtime::LogLevel::kWarn, "frame",
                         std::string("cannot capture a local-map frame: ") + e.what());
    }
  }
  countFrameWrites();
}

// What the frame writer did since it was last asked: counted, failures logged.
void LocalMapper::countFrameWrites() {
  const auto r = frame_writer_->take();
  if (r.written) health_.count("frames", r.written);
  if (r.dropped) health_.count("frames_dropped", r.dropped);
  for (const auto& e : r.errors) {
    health_.count("frame_failures");
    ctx_.log.throttled(runtime::LogLevel::kWarn, "frame", "cannot write a local-map frame: " + e);
  }
}

core::LocalStageOptions stageOptions(const Options& o) {
  core::LocalStageOptions l;
  l.local_map = o.local_map;
  l.beam_rotation = o.beam_rotation;
  l.window_cells = o.window_cells;
  l.update_rate = o.update_rate;
  l.conglomerate_tolerance = o.conglomerate_tolerance;
  l.snapshot_changed_only = o.snapshot_changed_only;
  l.hand_on_evicted = o.publish_evicted;
  l.max_extrapolation_ms = o.max_extrapolation_ms;
  l.max_pose_gap_ms = o.max_pose_gap_ms;
  l.pose_uncertainty = o.pose_uncertainty;
  l.max_position_sigma_m = o.max_position_sigma_m;
  l.verify_prior = o.readback != Options::Readback::kOff;
  l.verify.new_threshold = o.verify_new_threshold;
  l.verify.vanished_threshold = o.verify_vanished_threshold;
  return l;
}

LocalMapper::LocalMapper(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), opt_(std::move(o)), pipeline_(stageOptions(opt_)) {
  evicted_sink_ = [this](std::span<const core::ValuedBox> b) { publishSnapshot(helimap_msg_SNAPSHOT_EVICTED, b); };
  window_sink_ = [this](std::span<const core::ValuedBox> b) { publishSnapshot(helimap_msg_SNAPSHOT_WINDOW, b); };
}

void LocalMapper::configure(dds::Executor& exec) {
  auto& p = ctx_.participant;
  const auto scan_qos = dds::profiles::scan();
  dds::Qos scan_rq = scan_qos;
  scan_rq.deadline(std::chrono::nanoseconds(DDS_INFINITY));
  scan_reader_ =
      std::make_unique<dds::Subscription<helimap_msg_ScanBatch>>(p, dds::topics::kScanBatch, scan_qos, scan_rq);
  const auto nav_qos = dds::profiles::nav();
  dds::Qos nav_rq = dds::profiles::nav(256);
  nav_rq.livelinessAutomatic(std::chrono::nanoseconds(DDS_INFINITY));
  nav_reader_ = std::make_unique<dds::Subscription<helimap_msg_NavState>>(p, dds::topics::kNavState, nav_qos, nav_rq);
  snap_writer_ = std::make_unique<dds::Publication<helimap_msg_LocalMapSnapshot>>(p, dds::topics::kLocalMap,
                                                                                  dds::profiles::snapshot());

  // Our own vehicle's nav source: a liveliness loss of its writer, or no pose
  // of ours for nav_deadline_ms (checked every 25 ms), stops integration. The
  // DDS deadline status is per instance of every vehicle, so we keep our own.
  exec.add(*nav_reader_,
           {[this] { onNav(); },
            [this](const dds::LivelinessChange& lc) {
              if (lc.not_alive_count_change > 0 && nav_writer_ != 0 && lc.last_publication_handle == nav_writer_)
                setNavLost(true, "nav source liveliness lost");
            },
            nullptr});
  exec.add(*scan_reader_, {[this] { onScan(); }, nullptr, nullptr});
  // read-back: the shared map (a live replica) and/or a prior map file seed the window's prior layer
  using RB = Options::Readback;
  if (opt_.readback == RB::kPrior || opt_.readback == RB::kBoth) {
    if (opt_.prior_file.empty())
      throw std::runtime_error("readback " + std::string(opt_.readback == RB::kPrior ? "prior" : "both") +
                               " needs prior_file");
    if (opt_.prior_file.size() > 3 && opt_.prior_file.compare(opt_.prior_file.size() - 3, 3, ".bt") == 0) {
      // an OctoMap file: our own validating reader, into a tree on the global maps' lattice
      try {
        const auto bt = io::readBt(opt_.prior_file);
        core::KdTreeOptions to;
        to.initial_box = {core::Vec3(-128, -128, -32), core::Vec3(128, 128, 32)};
        to.min_cell_size_m = std::max(bt.resolution, 0.05);
        prior_map_.emplace(to);
        io::importBt(bt, *prior_map_);
      } catch (const io::BtFormatError& e) {
        throw std::runtime_error(opt_.prior_file + ": not a usable prior map: " + e.what());
      }
    } else {
      const auto bytes = io::readFile(opt_.prior_file);
      if (!bytes) throw std::runtime_error(opt_.prior_file + ": no such prior map file");
      try {
        prior_map_ = core::decodeMap(*bytes).tree;
      } catch (const core::MapFormatError& e) {
        throw std::runtime_error(opt_.prior_file + ": not a usable prior map: " + e.what());
      }
    }
    ctx_.log.info("prior map " + opt_.prior_file + ": " + std::to_string(prior_map_->leafCount()) + " leaves");
  }
  if (opt_.readback == RB::kShared || opt_.readback == RB::kBoth) {
    replica_ = std::make_unique<live::ReplicaClient>(p, exec);
    replica_->onApplied([this](std::span<const core::DeltaLeaf> leaves) {
      if (!pipeline_.map().placed()) return;
      for (const auto& l : leaves) {
        if (opt_.readback == Options::Readback::kBoth && l.value == 0) continue;  // the file's prior stays
        pipeline_.setPrior(l.box, l.value);
      }
      health_.count("readback_deltas");
    });
    replica_->onSnapshot([this] { refreshWindowPrior(); });
  }
  if (opt_.readback != RB::kOff) {
    pipeline_.setSeed([this](const core::Box& b) { return priorValue(b); });
    changes_writer_ = std::make_unique<dds::Publication<helimap_msg_MapChangeEvent>>(p, dds::topics::kMapChanges,
                                                                                     dds::profiles::delta());
  }
  // live queries on this vehicle's window (map id = vehicle id)
  queries_ = std::make_unique<live::QueryServer>(
      p, exec, ctx_.vehicle_id, [this](const core::QueryRequest& r) { return core::answer(pipeline_.map(), r); },
      [this] { return snap_seq_; }, live::QueryBudget{opt_.query_cpu_share});
  // percentiles sort their window: once a second (the Diagnostics period), not per batch
  exec.every(
      std::chrono::seconds(1), [this] { reportLatency(); }, std::chrono::milliseconds(250));
  if (!opt_.frames_dir.empty()) {
    frame_writer_ = std::make_unique<io::BackgroundWriter>(4);
    exec.every(runtime::toRealSeconds(opt_.frame_period_s), [this] { writeFrame(); });
  }
  // the nav deadline and batches waiting for a pose (a pose's arrival releases them at once; this
  // clock only bounds the deadline check and drops batches that waited pending_limit_s)
  exec.every(
      std::chrono::milliseconds(25),
      [this] {
        if (!pipeline_.poses().empty() && !nav_lost_ &&
            std::chrono::steady_clock::now() - last_nav_ >
                std::chrono::microseconds(static_cast<int64_t>(opt_.nav_deadline_ms * 1000)))
          setNavLost(true, "nav deadline missed (no pose for " +
                               std::to_string(static_cast<int>(opt_.nav_deadline_ms)) + " ms)");
        processPending();
        // integration paused (no batches: the flight ended, nav lost, a stalled driver) with changes not yet
        // handed on: they go now, not when integration resumes or at shutdown
        if (oldest_unsnapped_ns_ > 0 &&
            std::chrono::steady_clock::now() - last_integrated_ > std::chrono::milliseconds(100))
          pipeline_.finish(window_sink_);
      },
      std::chrono::milliseconds(10));  // a bound, not a pace: it rides on the nav's and the driver's wake-ups
}

int32_t LocalMapper::priorValue(const core::Box& b) const {
  const core::Vec3 c = b.center();
  if (replica_ && replica_->ready())
    if (const auto l = replica_->replica().tree().leafAt(c); l && l->value != 0) return l->value;
  if (prior_map_)
    if (const auto l = prior_map_->leafAt(c)) return l->value;
  return 0;
}

void LocalMapper::refreshWindowPrior() {
  const auto& m = pipeline_.map();
  if (!m.placed()) return;
  const auto& d = m.options().dims;
  for (int x = 0; x < d[0]; ++x)
    for (int y = 0; y < d[1]; ++y)
      for (int z = 0; z < d[2]; ++z) {
        const core::Box b = m.cellBox({x, y, z});
        pipeline_.setPrior(b, priorValue(b));
      }
  health_.count("readback_refreshes");
  window_seeded_ = true;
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
    if (const std::string why = core::checkNav(m.stamp_ns, m.position_ned_m, m.rpy_rad, core::NavLimits{});
        !why.empty()) {
      health_.reject(why.substr(0, why.find(':')));
      ctx_.log.throttled(runtime::LogLevel::kWarn, "nav_check", "a NavState refused: " + why);
      return;
    }
    if (!stampNear(m.stamp_ns, m.stamp_ns, info.source_timestamp, "nav_stamp_skew", "NavState")) return;
    nav_writer_ = info.publication_handle;
    last_nav_ = std::chrono::steady_clock::now();
    core::StampedPose sp;
    sp.stamp_ns = m.stamp_ns;
    sp.pose.position = core::Vec3(m.position_ned_m[0], m.position_ned_m[1], m.position_ned_m[2]);
    sp.pose.orientation = core::Quat(core::rotationFromRpy(m.rpy_rad[0], m.rpy_rad[1], m.rpy_rad[2]));
    if (m.quality == helimap_msg_NAV_QUALITY_INVALID) {
      health_.reject("invalid_nav");  // never integrated
      return;
    }
    if (m.quality != helimap_msg_NAV_QUALITY_GOOD && m.quality != helimap_msg_NAV_QUALITY_DEGRADED) {
      health_.reject("unknown_nav_quality");
      ctx_.log.throttled(runtime::LogLevel::kWarn, "nav_quality",
                         "a NavState with quality " + std::to_string(int(m.quality)) + " (not 0, 1 or 2): ignored");
      return;
    }
    // 0: no sigma given; NaN, infinity, negative: no certainty (the pipeline skips it under the weight rule)
    const double sigma = m.position_sigma_m == 0 ? 0.0 : static_cast<double>(m.position_sigma_m);
    if (!pipeline_.pushPose(sp, sigma, m.quality == helimap_msg_NAV_QUALITY_DEGRADED)) {
      health_.reject("bad_nav");
      return;
    }
    if (m.quality == helimap_msg_NAV_QUALITY_DEGRADED) health_.count("nav_degraded");
    health_.count("nav_in");
    setNavLost(false, "");
  });
  // a batch waiting for this pose goes now, not at the next 10 ms tick
  if (!pending_.empty()) processPending();
}

bool LocalMapper::stampNear(int64_t first_ns, int64_t last_ns, int64_t written_realtime_ns, const char* counter,
                            const char* what, uint64_t n) {
  if (opt_.max_stamp_skew_ms <= 0) return true;
  // this process's clock when the sample was written: now less the time it waited in the queue
  // (DDS's source timestamp, CLOCK_REALTIME of the writer), so that a stall here is not skew
  const double speed = runtime::missionSpeed();
  const double queued =
      written_realtime_ns > 0 ? std::max<double>(0, double(runtime::realtimeNs() - written_realtime_ns)) * speed : 0.0;
  const double at_write = static_cast<double>(runtime::missionNowNs()) - queued;
  const double tol = opt_.max_stamp_skew_ms * 1e6 * speed;
  const double ahead = static_cast<double>(last_ns) - at_write;
  const double behind = at_write - static_cast<double>(first_ns);
  if (ahead <= tol && behind <= tol) return true;
  health_.reject(counter, std::max<uint64_t>(1, n));
  char b[256];
  std::snprintf(b, sizeof b,
                "a %s stamped %.3f s %s this process's clock refused (max_stamp_skew_ms %.0f: a clock stepped between "
                "processes would pair samples with the poses of another moment)",
                what, (ahead > tol ? ahead : behind) * 1e-9, ahead > tol ? "ahead of" : "behind",
                opt_.max_stamp_skew_ms);
  ctx_.log.throttled(runtime::LogLevel::kWarn, counter, b);
  return false;
}

void LocalMapper::onScan() {
  scan_reader_->take([&](const helimap_msg_ScanBatch& b, const dds_sample_info_t& info) {
    if (b.vehicle_id != ctx_.vehicle_id) return;
    uint32_t max_slot_seen = 0;
    if (const std::string why = live::checkScanBatch(b, max_slot_seen); !why.empty()) {
      health_.reject(why.substr(0, why.find(':')), std::max<uint64_t>(1, b.samples._length));
      ctx_.log.throttled(runtime::LogLevel::kWarn, "scan_check", "a ScanBatch refused: " + why);
      return;
    }
    if (b.samples._length > 0 &&
        !stampNear(b.first_stamp_ns,
                   b.first_stamp_ns + static_cast<int64_t>(max_slot_seen) * static_cast<int64_t>(b.sample_period_ns),
                   info.source_timestamp, "scan_stamp_skew", "ScanBatch", b.samples._length))
      return;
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
  const int64_t limit = static_cast<int64_t>(opt_.pending_limit_s * 1e9);
  const int64_t now = runtime::missionNowNs();
  health_.queueDepth(static_cast<uint32_t>(pending_.size()));
  while (!pending_.empty()) {
    Pending& p = pending_.front();
    const bool poses_cover = pipeline_.posesCover(p.last_stamp_ns);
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
  timed_.clear();
  timed_.reserve(p.samples.size());
  for (const auto& s : p.samples) {
    if (s.status != helimap_msg_SAMPLE_HIT && s.status != helimap_msg_SAMPLE_MISS) {
      health_.reject("status_rejected");
      continue;
    }
    if (!std::isfinite(s.azimuth_rad) || !std::isfinite(s.elevation_rad) || !std::isfinite(s.range_m) ||
        s.range_m < 0) {
      health_.reject("sample_not_finite");
      continue;
    }
    core::TimedSample x;
    x.stamp_ns = p.first_stamp_ns + static_cast<int64_t>(s.slot) * p.period_ns;
    x.azimuth_rad = s.azimuth_rad;
    x.elevation_rad = s.elevation_rad;
    x.range_m = s.range_m;
    x.no_return = s.status == helimap_msg_SAMPLE_MISS;
    timed_.push_back(x);
  }
  core::SensorLimits lim = opt_.limits;
  if (opt_.use_batch_range_limits) {
    lim.min_range_m = p.min_range_m;
    lim.max_range_m = p.max_range_m;
  }
  if (!timed_.empty() && (oldest_unsnapped_ns_ < 0 || timed_.front().stamp_ns < oldest_unsnapped_ns_))
    oldest_unsnapped_ns_ = timed_.front().stamp_ns;
  const auto c = pipeline_.integrate(timed_, p.mount, lim, evicted_sink_, window_sink_);
  if (c.no_pose) health_.reject("no_pose", c.no_pose);
  if (c.uncertain_pose) health_.reject("uncertain_pose", c.uncertain_pose);
  if (c.weight < 1) health_.count("weighted_samples", timed_.size() - c.no_pose - c.uncertain_pose);
  for (size_t r = 0; r < c.by_result.size(); ++r) {
    const auto n = c.by_result[r];
    if (!n) continue;
    const auto k = static_cast<core::SampleResult>(r);
    if (k == core::SampleResult::kHit)
      health_.count("hits", n);
    else if (k == core::SampleResult::kMiss)
      health_.count("misses", n);
    else
      health_.reject(core::toString(k), n);
  }
  const uint64_t integrated = timed_.size() - c.no_pose - c.uncertain_pose;
  if (integrated == 0) return false;
  health_.out(integrated);
  const int64_t done_ns = runtime::missionNowNs();
  last_integrated_ = std::chrono::steady_clock::now();
  latency_us_.add(std::max(0.0, (done_ns - p.last_stamp_ns) * 1e-3));
  // per sample: each one's own stamp -> in the window (the first of a batch waited for the batch to fill)
  for (const auto& x : timed_) {
    const double us = std::max(0.0, (done_ns - x.stamp_ns) * 1e-3);  // a stamp ahead of the clock counts as 0
    sample_latency_us_.add(us);
  }
  if (opt_.readback != Options::Readback::kOff && !window_seeded_ && pipeline_.map().placed()) refreshWindowPrior();
  health_.set("queries", queries_->counters().requests);
  health_.set("query_errors", queries_->counters().errors);
  health_.set("queries_rate_limited", queries_->counters().rate_limited);
  if (changes_writer_) {
    for (const auto& e : pipeline_.takeEvents()) {
      helimap_msg_MapChangeEvent m{};
      m.vehicle_id = ctx_.vehicle_id;
      m.seq = ++change_seq_;
      m.stamp_ns = runtime::missionNowNs();
      m.kind =
          e.kind == core::ChangeKind::kNew ? helimap_msg_CHANGE_NEW_OBSTACLE : helimap_msg_CHANGE_VANISHED_OBSTACLE;
      m.cell = live::wireBox(e.cell, e.own);
      m.prior_value = e.prior;
      runtime::writeOrDrop(ctx_, health_, *changes_writer_, m, "map change event");
      health_.count(e.kind == core::ChangeKind::kNew ? "changes_new" : "changes_vanished");
    }
    health_.set("changes_confirmed_cells", pipeline_.confirmedCells());
  }
  health_.set("local_map_moves", pipeline_.map().stats().moves);
  health_.set("cell_visits", pipeline_.map().stats().cell_visits);
  // end points waiting for a second one, and those confirmed or dropped (clamped visit mode)
  health_.set("hits_confirmed", pipeline_.map().stats().hits_confirmed);
  health_.set("hits_unconfirmed", pipeline_.map().stats().hits_unconfirmed);
  health_.set("hits_waiting", pipeline_.map().pendingHits());
  if (pipeline_.map().stats().moves != window_reported_moves_) {
    // the window's box for the ground view (it changes only when the window moves):
    // signed millimetres (two's complement)
    const auto& m = pipeline_.map();
    window_reported_moves_ = m.stats().moves;
    const core::Vec3 lo = m.origin();
    const auto& d = m.options().dims;
    static const char* kLo[3] = {"window_lo_n_mm", "window_lo_e_mm", "window_lo_d_mm"};
    static const char* kHi[3] = {"window_hi_n_mm", "window_hi_e_mm", "window_hi_d_mm"};
    for (int i = 0; i < 3; ++i) {
      const double hi = lo[i] + d[i] * m.options().cell_size_m;
      health_.set(kLo[i], static_cast<uint64_t>(static_cast<int64_t>(std::llround(lo[i] * 1000))));
      health_.set(kHi[i], static_cast<uint64_t>(static_cast<int64_t>(std::llround(hi * 1000))));
    }
  }
  return true;
}

void LocalMapper::publishSnapshot(uint8_t kind, std::span<const core::ValuedBox> fresh) {
  // what a timed-out write of this kind could not send goes first
  auto& carry = kind == helimap_msg_SNAPSHOT_WINDOW ? carry_window_ : carry_evicted_;
  std::vector<core::ValuedBox> joined;
  std::span<const core::ValuedBox> boxes = fresh;
  if (!carry.empty()) {
    joined.swap(carry);
    joined.insert(joined.end(), fresh.begin(), fresh.end());
    boxes = joined;
  }
  wire_.clear();
  wire_.reserve(boxes.size());
  for (const auto& b : boxes) wire_.push_back(live::wireBox(b.box, b.value));
  helimap_msg_LocalMapSnapshot s{};
  s.vehicle_id = ctx_.vehicle_id;
  s.seq = ++snap_seq_;
  s.stamp_ns = runtime::missionNowNs();
  s.kind = kind;
  const core::Vec3 o = pipeline_.map().origin();
  for (int i = 0; i < 3; ++i) {
    s.origin_ned_m[i] = o[i];
    s.dims[i] = static_cast<uint32_t>(opt_.local_map.dims[i]);
  }
  s.cell_size_m = static_cast<float>(opt_.local_map.cell_size_m);
  s.value_kind = opt_.local_map.rule == core::UpdateRule::kThesis ? 0 : 1;
  s.oldest_sample_stamp_ns = oldest_unsnapped_ns_ > 0 ? oldest_unsnapped_ns_ : 0;
  if (kind == helimap_msg_SNAPSHOT_WINDOW) oldest_unsnapped_ns_ = -1;
  dds::borrow(s.boxes, wire_);
  if (!runtime::writeOrDrop(ctx_, health_, *snap_writer_, s, "local map snapshot")) {
    // the cells it carried are no longer marked changed: they go out again, first, with the next one
    // of the same kind (the global mapper applies a snapshot's boxes in order: newer values win)
    auto& carry = kind == helimap_msg_SNAPSHOT_WINDOW ? carry_window_ : carry_evicted_;
    carry.insert(carry.end(), boxes.begin(), boxes.end());
    if (carry.size() > kMaxCarry) {
      health_.count("snapshot_cells_lost", carry.size() - kMaxCarry);
      carry.erase(carry.begin(), carry.end() - static_cast<std::ptrdiff_t>(kMaxCarry));
    }
    return;
  }
  health_.count(kind == helimap_msg_SNAPSHOT_WINDOW ? "snapshots" : "eviction_snapshots");
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<LocalMapper, Options>(
      "local_mapper", "helimap-local-mapper",
      "Integrates ScanBatch samples into the local certainty grid with per-sample poses; publishes LocalMapSnapshot.",
      true, &describe);
}

}  // namespace helimap::local_mapper

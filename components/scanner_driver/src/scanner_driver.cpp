#include "helimap/scanner_driver/scanner_driver.hpp"

#include "helimap/live/live.hpp"
#include "helimap/runtime/mission_clock.hpp"

#include <fcntl.h>
#include <poll.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>

namespace helimap::scanner_driver {

void describe(config::Schema& s, Options& o) {
  s.choice(
      "source", o.source, "where the bytes come from",
      {{"sim", Options::Source::kSim}, {"serial", Options::Source::kSerial}, {"capture", Options::Source::kCapture}});
  s.choice("protocol", o.protocol, "wire protocol",
           {{"ascii", Options::Protocol::kAscii},
            {"binary", Options::Protocol::kBinary},
            {"block", Options::Protocol::kBlock}});
  s.field("device", o.device, "serial device or pty path (source: serial)");
  s.field("baud", o.baud, "line rate", {300, 4000000});
  s.field("reopen_interval_s", o.reopen_interval_s, "retry a vanished device this often", {0.01, 60});
  s.field("capture_file", o.capture_file, "capture of the stream (source: capture)");
  s.field("paced", o.paced, "capture: replay at the sample rate (false: as fast as possible)");
  s.field("capture_t0_s", o.capture_t0_s, "mission time of the capture's line 0", {-1e9, 1e9});
  s.field("exit_at_end", o.exit_at_end, "exit 0 when the capture or the simulated flight ends");
  s.field("calibration", o.calibration, "laser calibration YAML (docs/formats.md)");
  s.field("batch_rate_hz", o.batch_rate_hz, "ScanBatch rate", {0.1, 10000});
  s.field("sensor_id", o.sensor_id, "sensor id on the vehicle");
  s.section("filter", [&](config::Schema& f) { config::describe(f, o.filter); });
  s.section("sim", [&](config::Schema& m) {
    m.field("world", o.world, "world YAML (docs/formats.md)");
    m.field("flight_plan", o.flight_plan, "flight plan YAML giving the true poses");
    m.field("max_range_m", o.sim_max_range_m, "physical reach (65 ft overcast, 45 ft sun)", {0.1, 1000});
    m.field("range_sigma_m", o.sim_range_sigma_m, "Gaussian range noise", {0, 100});
    m.field("spurious_prob", o.sim_spurious_prob, "probability of a spurious short return", {0, 1});
    m.field("dropout_prob", o.sim_dropout_prob, "probability of no return although in range", {0, 1});
    m.field("seed", o.sim_seed, "random seed");
    m.field("start_delay_s", o.sim_start_delay_s, "flight t=0 at this mission time", {0, 1e6});
    m.field("follow_route", o.sim_follow_route, "fly the vehicle's Route (helimap/route) from its start time on");
    m.field("write_period_ms", o.sim_write_period_ms,
            "the simulated laser writes the samples it has taken into the pty this often", {0.1, 100});
    m.choice("transport", o.sim_transport,
             "pty: the simulated PIC writes into a pseudo-terminal from a thread of its own, read as a serial "
             "line; inline: the driver's clock hands the same bytes to the parser at the same write period "
             "(no thread, no pty: for many vehicles on one host)",
             {{"pty", Options::SimTransport::kPty}, {"inline", Options::SimTransport::kInline}});
  });
}

namespace {
speed_t baudConstant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 921600:
      return B921600;
    default:
      return B38400;
  }
}

// Opens a tty raw, non-blocking, 8N1 at the baud rate. -1 on failure (errno).
int openTty(const std::string& path, int baud) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOCTTY | O_NONBLOCK);
  if (fd < 0) return -1;
  termios t{};
  if (tcgetattr(fd, &t) == 0) {
    cfmakeraw(&t);
    t.c_cflag |= CLOCAL | CREAD;
    t.c_cflag &= ~(CSTOPB | PARENB);
    t.c_cflag = (t.c_cflag & ~CSIZE) | CS8;
    cfsetispeed(&t, baudConstant(baud));
    cfsetospeed(&t, baudConstant(baud));
    t.c_cc[VMIN] = 0;
    t.c_cc[VTIME] = 0;
    tcsetattr(fd, TCSANOW, &t);
  }
  return fd;
}
}  // namespace

struct ScannerDriver::Impl {
  runtime::Context& ctx;
  runtime::Health& health;
  Options opt;
  core::LaserCalibration cal;
  std::unique_ptr<dds::Publication<helimap_msg_ScanBatch>> writer;
  core::AsciiParser ascii;
  core::BinaryParser binary;
  std::unique_ptr<core::ScanFilter> filter;
  std::vector<core::RawRecord> raw, filtered;
  int fd = -1;
  std::ifstream capture;
  bool capture_eof = false;
  bool source_done = false;
  std::chrono::steady_clock::time_point next_open{};
  int64_t period_ns = 2'000'000;
  uint64_t slots_per_batch = 25;
  uint64_t seq = 0;
  // live clock model: stamp(i) = offset + i * period, offset = min(recv - i*period)
  bool have_offset = false;
  int64_t offset_ns = 0;
  uint64_t last_bad_report = 0;
  // pending records of the current batch
  uint64_t batch_index = std::numeric_limits<uint64_t>::max();
  std::vector<helimap_msg_ScanSample> batch;
  uint32_t batch_rejected = 0;
  std::vector<std::pair<uint64_t, helimap_msg_ScanSample>> paced_queue;  // capture: waiting for their time
  // simulation through a pty
  std::thread sim_thread;
  std::atomic<bool> sim_stop{false};
  int sim_master = -1;
  std::string sim_slave;
  core::World world;
  // the true trajectory the simulated laser flies; replaced (under the mutex)
  // when a Route arrives (sim.follow_route), read by the simulation thread
  std::shared_ptr<const std::vector<core::NavSample>> truth;
  std::mutex truth_mu;
  core::FlightPlan plan;
  uint64_t route_seq = 0;
  std::unique_ptr<dds::Subscription<helimap_msg_Route>> route_reader;
  std::shared_ptr<const std::vector<core::NavSample>> currentTruth() {
    std::lock_guard<std::mutex> g(truth_mu);
    return truth;
  }
  void onRoute() {
    route_reader->take([&](const helimap_msg_Route& r, const dds_sample_info_t&) {
      if (r.vehicle_id != ctx.vehicle_id || r.seq <= route_seq) return;
      const auto route = live::routeFromWire(r);
      if (!route) {
        health.reject("bad_route");
        return;
      }
      const auto& wp = route->waypoints;
      route_seq = r.seq;
      const int64_t delay = static_cast<int64_t>(opt.sim_start_delay_s * 1e9);
      auto next = std::make_shared<const std::vector<core::NavSample>>(
          core::spliceRoute(*currentTruth(), r.start_stamp_ns - delay, wp, r.speed_mps, plan, 100.0, r.hover_s));
      std::lock_guard<std::mutex> g(truth_mu);
      truth = std::move(next);
      health.count("routes");
    });
  }

  Impl(runtime::Context& c, runtime::Health& h, Options o) : ctx(c), health(h), opt(std::move(o)) {}

  int64_t stampOf(uint64_t index) const {
    if (opt.source == Options::Source::kCapture)
      return static_cast<int64_t>(std::llround(opt.capture_t0_s * 1e9)) + static_cast<int64_t>(index) * period_ns;
    return offset_ns + static_cast<int64_t>(index) * period_ns;
  }

  void observeReceive(uint64_t index, int64_t recv_ns) {
    const int64_t o = recv_ns - static_cast<int64_t>(index) * period_ns;
    if (!have_offset || o < offset_ns) {
      offset_ns = o;
      have_offset = true;
      late_since_ns = INT64_MIN;
    } else {
      offset_ns += 1000;  // let the model follow a slow clock drift (1 us per read)
      if (offset_ns > o) offset_ns = o;
      // every read over 100 ms (real) later than the model for 0.5 s, by the same amount: the
      // clock was stepped forward, follow it. Not a stall: after one the queued bytes come at once,
      // or drain at the line's rate, and the lateness falls; not jitter: it stays within 50 ms. (A
      // step back needs nothing: the earliest read wins at once.)
      const double speed = runtime::missionSpeed();
      if (static_cast<double>(o - offset_ns) > 100e6 * speed) {
        if (late_since_ns == INT64_MIN ||
            static_cast<double>(std::max(late_max_ns, o) - std::min(late_min_ns, o)) > 50e6 * speed) {
          late_since_ns = recv_ns;  // (again) from here: the lateness must hold still
          late_min_ns = late_max_ns = o;
        }
        late_min_ns = std::min(late_min_ns, o);
        late_max_ns = std::max(late_max_ns, o);
        if (static_cast<double>(recv_ns - late_since_ns) > speed * 500e6) {
          ctx.log.warn("the clock was stepped forward by " + std::to_string((late_min_ns - offset_ns) / 1000000) +
                       " ms (every read that late for 0.5 s): sample stamps follow it");
          health.count("clock_steps");
          offset_ns = late_min_ns;
          late_since_ns = INT64_MIN;
        }
      } else {
        late_since_ns = INT64_MIN;
      }
    }
  }
  int64_t late_since_ns = INT64_MIN, late_min_ns = 0, late_max_ns = 0;

  void flushBatch() {
    if (batch.empty() && batch_rejected == 0) return;
    helimap_msg_ScanBatch b{};
    b.vehicle_id = ctx.vehicle_id;
    b.sensor_id = opt.sensor_id;
    b.seq = ++seq;
    b.first_stamp_ns = stampOf(batch_index * slots_per_batch);
    b.sample_period_ns = period_ns;
    b.rejected = batch_rejected;
    for (int i = 0; i < 3; ++i) {
      b.mount.offset_body_m[i] = static_cast<float>(cal.mount_offset_m[i]);
      b.mount.rpy_rad[i] = static_cast<float>(cal.mount_rpy_rad[i]);
    }
    b.mount.rpy_rad[1] -= static_cast<float>(cal.mount_tilt_down_rad);
    b.min_range_m = static_cast<float>(cal.min_range_m);
    b.max_range_m = static_cast<float>(cal.max_range_m);
    dds::borrow(b.samples, batch);
    if (runtime::writeOrDrop(ctx, health, *writer, b, "scan batch")) {  // lost: its samples are not mapped
      health.out(batch.size());
      health.count("batches");
    } else {
      health.count("samples_dropped", batch.size());
    }
    batch.clear();
    batch_rejected = 0;
  }

  void addSample(uint64_t index, const helimap_msg_ScanSample* s) {
    const uint64_t bi = index / slots_per_batch;
    if (bi != batch_index) {
      flushBatch();
      batch_index = bi;
    }
    const uint64_t slot = index - bi * slots_per_batch;
    if (s) {
      helimap_msg_ScanSample x = *s;
      x.slot = static_cast<uint32_t>(slot);
      batch.push_back(x);
    } else {
      ++batch_rejected;
    }
    // the batch's last slot is in: it leaves now, not when the next batch begins
    if (slot + 1 == slots_per_batch) flushBatch();
  }

  // ---- the device watcher: a thread that waits for the fd to be readable
  // and hands the read to the executor (no polling period on the hot path)
  dds::Executor* exec = nullptr;
  std::thread watch_thread;
  std::atomic<int> watch_fd{-1};
  std::mutex watch_mu;
  std::condition_variable watch_cv;
  bool watch_pending = false;  // a read is posted and not yet done (under watch_mu)
  bool watch_stop = false;     // under watch_mu
  bool stopped = false;        // deactivated: no more reads, no more batches
  void setFd(int f) {
    fd = f;
    watch_fd = f;
  }
  void startWatcher() {
    if (watch_thread.joinable() || !exec) return;
    watch_thread = std::thread([this] {
      for (;;) {
        {
          std::unique_lock<std::mutex> g(watch_mu);
          watch_cv.wait(g, [&] { return watch_stop || !watch_pending; });
          if (watch_stop) return;
        }
        const int f = watch_fd.load();
        if (f < 0) {
          std::unique_lock<std::mutex> g(watch_mu);
          watch_cv.wait_for(g, std::chrono::milliseconds(20), [&] { return watch_stop; });
          continue;
        }
        pollfd pf{f, POLLIN, 0};
        if (::poll(&pf, 1, 50) <= 0) continue;
        {
          std::lock_guard<std::mutex> g(watch_mu);
          if (watch_stop) return;
          watch_pending = true;
        }
        exec->post([this] {
          pollTimed();
          {
            std::lock_guard<std::mutex> g(watch_mu);
            watch_pending = false;
          }
          watch_cv.notify_one();
        });
      }
    });
  }
  // a read of the source (the watcher's and the clock's), timed for the diagnostics
  void pollTimed() {
    const auto t0 = std::chrono::steady_clock::now();
    if (opt.source == Options::Source::kCapture)
      pollCapture();
    else if (opt.source == Options::Source::kSim && opt.sim_transport == Options::SimTransport::kInline)
      pollInline();
    else
      pollDevice();
    health.processingTime(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  void stopWatcher() {
    {
      std::lock_guard<std::mutex> g(watch_mu);
      watch_stop = true;
    }
    watch_cv.notify_all();
    if (watch_thread.joinable()) watch_thread.join();
  }

  void handle(const core::RawRecord& r) {
    health.in();
    if (r.kind == core::RawRecord::Kind::kRejected) {
      health.reject(core::toString(r.reason));
      addSample(r.index, nullptr);
      return;
    }
    helimap_msg_ScanSample s{};
    s.azimuth_rad = static_cast<float>(cal.angle(r.angle_count));
    s.elevation_rad = 0.f;
    s.angle_count = r.angle_count;
    s.range_count = r.range_count;
    if (r.kind == core::RawRecord::Kind::kNoReturn) {
      s.status = helimap_msg_SAMPLE_MISS;
      s.range_m = static_cast<float>(cal.max_range_m);
      if (r.angle_recovered) health.count("angles_recovered");
    } else {
      const double range = cal.range(r.range_count);
      s.range_m = static_cast<float>(range);
      s.status = range >= cal.max_range_m ? helimap_msg_SAMPLE_MISS : helimap_msg_SAMPLE_HIT;
    }
    if (opt.source == Options::Source::kCapture && opt.paced) {
      paced_queue.emplace_back(r.index, s);
      return;
    }
    addSample(r.index, &s);
  }

  void process(std::span<const uint8_t> bytes, int64_t recv_ns) {
    raw.clear();
    if (opt.protocol == Options::Protocol::kAscii)
      ascii.feed(bytes, raw);
    else {
      const uint64_t restarts = binary.resyncs();
      binary.feed(bytes, raw);
      // the sensor's counter restarted: the slots after it say nothing about the time since; the
      // live clock model starts again from the receive times
      if (binary.resyncs() != restarts) have_offset = false;
    }
    pushRaw(recv_ns);
  }

  void pushRaw(int64_t recv_ns) {
    filtered.clear();
    for (const auto& r : raw) {
      if (opt.source != Options::Source::kCapture) observeReceive(r.index, recv_ns);
      filter->push(r, filtered);
    }
    for (const auto& r : filtered) handle(r);
    const uint64_t rej = health.rejected("bad_line") + health.rejected("bad_crc");
    if (rej > last_bad_report) {
      ctx.log.throttled(runtime::LogLevel::kWarn, "bad",
                        "corrupt input: " + std::to_string(rej) + " bad lines/frames so far");
      last_bad_report = rej;
    }
  }

  void finishStream() {
    raw.clear();
    if (opt.protocol == Options::Protocol::kAscii)
      ascii.finish(raw);
    else
      binary.finish(raw);
    pushRaw(runtime::missionNowNs());
    filtered.clear();
    filter->finish(filtered);
    for (const auto& r : filtered) handle(r);
  }

  // ---- sources ----
  void pollDevice() {
    if (stopped) return;
    if (fd < 0) {
      if (source_done) return;
      if (std::chrono::steady_clock::now() < next_open) return;
      setFd(openTty(opt.device, opt.baud));
      if (fd < 0) {
        ctx.log.throttled(runtime::LogLevel::kWarn, "open",
                          "cannot open " + opt.device + ": " + std::strerror(errno) + "; retrying");
        health.count("open_failures");
        next_open = std::chrono::steady_clock::now() +
                    std::chrono::milliseconds(static_cast<int>(opt.reopen_interval_s * 1000));
        return;
      }
      ctx.log.info("reading " + opt.device);
    }
    uint8_t buf[4096];
    for (;;) {
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n > 0) {
        process(std::span<const uint8_t>(buf, static_cast<size_t>(n)), runtime::missionNowNs());
        continue;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) break;
      if (n == 0) {
        // a tty in raw mode with VMIN=0 reads 0 when idle; only a hang-up is the end
        pollfd pf{fd, POLLIN, 0};
        if (::poll(&pf, 1, 0) <= 0 || !(pf.revents & (POLLHUP | POLLERR | POLLNVAL))) break;
      }
      // EOF or EIO: the device went away (a pty whose writer closed, a USB unplug)
      ::close(fd);
      setFd(-1);
      finishStream();
      flushBatch();
      if (opt.source == Options::Source::kSim && sim_done) {
        simulationOver();
      } else {
        ctx.log.warn(opt.device + " closed; reopening");
        health.count("reopens");
        next_open = std::chrono::steady_clock::now() +
                    std::chrono::milliseconds(static_cast<int>(opt.reopen_interval_s * 1000));
      }
      break;
    }
  }

  void pollCapture() {
    if (stopped) return;
    if (!capture_eof) {
      // read ahead: as fast as possible, or enough to stay ahead of the clock
      const size_t chunk = opt.paced ? 8192 : 65536;
      const size_t limit = opt.paced ? 4 * 500 : std::numeric_limits<size_t>::max();
      std::vector<uint8_t> buf(chunk);
      if (!opt.paced || paced_queue.size() < limit) {
        capture.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
        const auto n = capture.gcount();
        if (n > 0) process(std::span<const uint8_t>(buf.data(), static_cast<size_t>(n)), 0);
        if (!capture) {
          capture_eof = true;
          finishStream();
        }
      }
    }
    if (opt.paced) {
      const int64_t now = runtime::missionNowNs();
      size_t k = 0;
      while (k < paced_queue.size() && stampOf(paced_queue[k].first) <= now) {
        addSample(paced_queue[k].first, &paced_queue[k].second);
        ++k;
      }
      paced_queue.erase(paced_queue.begin(), paced_queue.begin() + static_cast<long>(k));
      // a batch is complete when the clock has passed its last slot
      if (batch_index != std::numeric_limits<uint64_t>::max() && stampOf((batch_index + 1) * slots_per_batch) <= now)
        flushBatch();
    }
    if (capture_eof && paced_queue.empty() && !source_done) {
      flushBatch();
      source_done = true;
      ctx.log.info("capture replayed: " + std::to_string(health.samplesIn()) + " samples");
      if (opt.exit_at_end) ctx.request_exit(0);
    }
  }

  // ---- simulation thread: writes what the PIC would send into a pty ----
  std::atomic<bool> sim_done{false};
  void startSim() {
    world = config::loadWorld(opt.world);
    if (opt.flight_plan.empty())
      throw config::ConfigError("scanner_driver: sim.flight_plan is required with source: sim");
    const auto f = config::loadFlightPlan(opt.flight_plan);
    plan = f.plan;
    truth = std::make_shared<const std::vector<core::NavSample>>(core::simulateFlight(f.plan, 100.0));
    core::RangefinderModel m;
    m.cal = cal;
    m.max_range_m = opt.sim_max_range_m;
    m.range_sigma_m = opt.sim_range_sigma_m;
    m.spurious_prob = opt.sim_spurious_prob;
    m.dropout_prob = opt.sim_dropout_prob;
    m.seed = opt.sim_seed + ctx.vehicle_id * 1000;
    // the simulated laser is the hardware: it runs on the true mission clock, so that a clock fault
    // a test injects into this process (runtime::ClockFault) moves the driver's stamps, not the laser
    sim = std::make_unique<SimLaser>(
        m, world, static_cast<uint64_t>(std::max<int64_t>(0, runtime::missionNowTrueNs()) / period_ns));
    if (opt.sim_transport == Options::SimTransport::kInline) {
      ctx.log.info("simulated laser in the driver's own thread (sim.transport: inline, no pty)");
      return;
    }
    sim_master = posix_openpt(O_RDWR | O_NOCTTY);
    if (sim_master < 0 || grantpt(sim_master) != 0 || unlockpt(sim_master) != 0)
      throw std::runtime_error(std::string("cannot create a pseudo-terminal: ") + std::strerror(errno));
    sim_slave = ptsname(sim_master);
    {  // raw mode on the pty so bytes pass unchanged
      termios t{};
      tcgetattr(sim_master, &t);
      cfmakeraw(&t);
      tcsetattr(sim_master, TCSANOW, &t);
    }
    opt.device = sim_slave;
    // open the slave first so no byte is lost
    setFd(openTty(opt.device, opt.baud));
    ctx.log.info("simulated laser on " + sim_slave);
    sim_thread = std::thread([this] {
      std::string out;
      bool over = false;
      while (!sim_stop) {
        out.clear();
        over = simFill(runtime::missionNowTrueNs(), out);
        size_t off = 0;
        while (off < out.size() && !sim_stop) {
          const ssize_t n = ::write(sim_master, out.data() + off, out.size() - off);
          if (n > 0)
            off += static_cast<size_t>(n);
          else
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
        if (over) break;
        // the next write: at the next write period on the mission clock
        const int64_t wp = static_cast<int64_t>(opt.sim_write_period_ms * 1e6);
        const int64_t next = (runtime::missionNowTrueNs() / wp + 1) * wp;
        std::this_thread::sleep_for(
            runtime::toReal(std::chrono::nanoseconds(std::max<int64_t>(100'000, next - runtime::missionNowTrueNs()))));
      }
      // let the reader drain, then hang up: the driver sees EOF
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      sim_done = true;
      ::close(sim_master);
      sim_master = -1;
    });
  }

  // The simulated PIC: the samples it has taken by `now` (true mission time), encoded in the wire
  // protocol into `out`. True once the flight is over (the last, partial block flushed into `out`).
  struct SimLaser {
    core::RangefinderSim sim;
    uint64_t i;               // the next sample's index
    core::BlockWriter block;  // protocol block: the PIC sends eight samples per frame
    SimLaser(const core::RangefinderModel& m, const core::World& w, uint64_t first) : sim(m, w), i(first) {}
  };
  std::unique_ptr<SimLaser> sim;
  bool simFill(int64_t now, std::string& out) {
    SimLaser& L = *sim;
    const int64_t t_start = static_cast<int64_t>(opt.sim_start_delay_s * 1e9);
    const auto tp = currentTruth();  // a route may have replaced it
    const auto& truth = *tp;
    const int64_t t_end = t_start + truth.back().stamp_ns;
    while (static_cast<int64_t>(L.i) * period_ns <= now) {
      const int64_t t = static_cast<int64_t>(L.i) * period_ns - t_start;
      if (static_cast<int64_t>(L.i) * period_ns > t_end) break;
      core::Pose body = truth.front().pose;
      if (t > 0) {
        const double k = t * 1e-9 * 100.0;
        const size_t a = std::min(truth.size() - 1, static_cast<size_t>(k));
        const size_t b = std::min(truth.size() - 1, a + 1);
        const auto p = core::interpolate({truth[a].stamp_ns, truth[a].pose}, {truth[b].stamp_ns, truth[b].pose},
                                         std::clamp<int64_t>(t, truth[a].stamp_ns, truth[b].stamp_ns));
        if (p) body = *p;
      }
      const auto s = L.sim.sample(L.i, body);
      if (opt.protocol == Options::Protocol::kAscii) {
        out += core::encodeAscii(s.no_return, s.angle_count, s.range_count);
      } else if (opt.protocol == Options::Protocol::kBlock) {
        L.block.push(L.i, {s.angle_count, s.range_count, s.no_return ? core::kFrameNoReturn : core::kFrameOk}, out);
      } else {
        const auto f = core::encodeFrame(static_cast<uint16_t>(L.i), s.angle_count, s.range_count,
                                         s.no_return ? core::kFrameNoReturn : core::kFrameOk);
        out.append(reinterpret_cast<const char*>(f.data()), f.size());
      }
      ++L.i;
    }
    if (static_cast<int64_t>(L.i) * period_ns <= t_end) return false;
    L.block.flush(out);  // the PIC sends the last, partial block padded
    return true;
  }

  // sim.transport: inline: the executor's clock takes the PIC's writes straight into the parser
  // (what the pty would have carried, at the same write period), with no thread and no pty
  std::string sim_out;
  void pollInline() {
    if (stopped || source_done || !sim) return;
    sim_out.clear();
    const bool over = simFill(runtime::missionNowTrueNs(), sim_out);
    if (!sim_out.empty())
      process(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(sim_out.data()), sim_out.size()),
              runtime::missionNowNs());
    if (!over) return;
    finishStream();
    flushBatch();
    sim_done = true;
    simulationOver();
  }
  // the simulated flight is over and its last batch out (both transports)
  void simulationOver() {
    source_done = true;
    ctx.log.info("simulated flight over");
    if (opt.exit_at_end) ctx.request_exit(0);
  }
  // the inline PIC's next write: at the next write period on the mission clock, as the pty thread's
  size_t timer = 0;
  void scheduleInline() {
    if (!exec || runtime::steppedTime()) return;
    if (stopped || source_done) {  // nothing more to simulate: the clock idles
      exec->reschedule(timer, std::chrono::steady_clock::now() + std::chrono::seconds(1));
      return;
    }
    const int64_t wp = std::max<int64_t>(100'000, static_cast<int64_t>(opt.sim_write_period_ms * 1e6));
    const int64_t now = runtime::missionNowTrueNs();
    const int64_t next = (now / wp + 1) * wp;
    exec->reschedule(timer, std::chrono::steady_clock::now() + runtime::toReal(std::chrono::nanoseconds(next - now)));
  }
};

ScannerDriver::ScannerDriver(runtime::Context ctx, Options o)
    : Component(std::move(ctx)), impl_(std::make_unique<Impl>(ctx_, health_, std::move(o))) {}

ScannerDriver::~ScannerDriver() {
  impl_->stopWatcher();
  if (impl_->sim_thread.joinable()) {
    impl_->sim_stop = true;
    impl_->sim_thread.join();
  }
  if (impl_->fd >= 0) ::close(impl_->fd);
}

void ScannerDriver::configure(dds::Executor& exec) {
  auto& im = *impl_;
  if (im.opt.source == Options::Source::kSerial && runtime::simulatedTime())
    throw std::runtime_error(
        "source=serial is a real rangefinder: it runs in real time only, not under simulated time "
        "(HELIMAP_MISSION_SPEED=" +
        std::to_string(runtime::missionSpeed()) + "; run the mission without --speed)");
  im.cal = config::loadCalibration(im.opt.calibration);
  im.period_ns = static_cast<int64_t>(std::llround(1e9 / im.cal.sample_rate_hz));
  im.slots_per_batch =
      std::max<uint64_t>(1, static_cast<uint64_t>(std::llround(im.cal.sample_rate_hz / im.opt.batch_rate_hz)));
  im.filter = std::make_unique<core::ScanFilter>(im.cal, im.opt.filter);
  const auto qos = dds::profiles::scan();
  im.writer = std::make_unique<dds::Publication<helimap_msg_ScanBatch>>(ctx_.participant, dds::topics::kScanBatch, qos);
  if (im.opt.source == Options::Source::kCapture) {
    im.capture.open(im.opt.capture_file, std::ios::binary);
    if (!im.capture)
      throw config::ConfigError("scanner_driver: cannot open capture_file '" + im.opt.capture_file + "'");
  }
  if (im.opt.source == Options::Source::kSim && im.opt.sim_follow_route) {
    im.route_reader = std::make_unique<dds::Subscription<helimap_msg_Route>>(ctx_.participant, dds::topics::kRoute,
                                                                             dds::profiles::route());
    exec.add(*im.route_reader, {[this] { impl_->onRoute(); }, nullptr, nullptr});
  }
  im.exec = &exec;
  // capture: paced on a 5 ms clock; a device: read when the watcher sees bytes,
  // the clock only (re)opens it
  const bool inline_sim =
      im.opt.source == Options::Source::kSim && im.opt.sim_transport == Options::SimTransport::kInline;
  const auto period =
      im.opt.source == Options::Source::kCapture ? runtime::toReal(std::chrono::milliseconds(5))
      : inline_sim ? runtime::toReal(std::chrono::nanoseconds(static_cast<int64_t>(im.opt.sim_write_period_ms * 1e6)))
                   : std::chrono::milliseconds(50);
  // a device's clock only (re)opens it: it rides on the other components' wake-ups
  const auto slack = im.opt.source == Options::Source::kCapture || inline_sim
                         ? std::chrono::nanoseconds::zero()
                         : std::chrono::nanoseconds(std::chrono::milliseconds(25));
  im.timer = exec.every(
      period,
      [this] {
        auto& i = *impl_;
        i.pollTimed();
        if (i.opt.source == Options::Source::kSim && i.opt.sim_transport == Options::SimTransport::kInline)
          i.scheduleInline();
        if (i.opt.protocol != Options::Protocol::kAscii) {  // the frame parser's counters, on this clock
          health_.set("binary_lost_slots", i.binary.lostFrames());
          health_.set("binary_out_of_order_frames", i.binary.outOfOrder());
          health_.set("binary_bad_crc", i.binary.badCrc());
          health_.set("binary_sequence_restarts", i.binary.resyncs());
        }
      },
      slack);
}

void ScannerDriver::activate() {
  if (impl_->opt.source == Options::Source::kSim) impl_->startSim();
  if (impl_->opt.source == Options::Source::kSim && impl_->opt.sim_transport == Options::SimTransport::kInline)
    impl_->scheduleInline();
  else if (impl_->opt.source != Options::Source::kCapture)
    impl_->startWatcher();
}

void ScannerDriver::deactivate() {
  impl_->stopWatcher();
  impl_->stopped = true;  // a read already posted, or the timer, does nothing now
  if (impl_->opt.protocol != Options::Protocol::kAscii) {
    const auto& b = impl_->binary;
    ctx_.log.info("binary stream: " + std::to_string(b.frames()) + " frames, " + std::to_string(b.blocks()) +
                  " blocks, " + std::to_string(b.lostFrames()) + " slots lost, " + std::to_string(b.outOfOrder()) +
                  " frames out of order, " + std::to_string(b.badCrc()) + " CRC failures, " +
                  std::to_string(b.resyncs()) + " sequence restarts");
  }
  impl_->sim_stop = true;
  impl_->flushBatch();
}

runtime::ComponentSpec spec() {
  return runtime::makeSpec<ScannerDriver, Options>(
      "scanner_driver", "helimap-scanner-driver",
      "Reads the laser rangefinder (PIC ASCII or binary frames; serial, pty, capture or simulated) and publishes "
      "ScanBatch.",
      true, &describe);
}

}  // namespace helimap::scanner_driver

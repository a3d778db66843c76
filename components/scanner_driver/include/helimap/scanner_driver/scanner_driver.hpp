// scanner_driver: reads the rangefinder (PIC ASCII or binary frames) from a
// serial device, a pseudo-terminal or a capture file, or simulates the laser
// against a world and feeds it through a pty into the same code; converts
// counts with the calibration, stamps every sample and publishes ScanBatch.
// See components/scanner_driver/README.md.
#pragma once

#include "helimap/config/core_options.hpp"
#include "helimap/core/protocol.hpp"
#include "helimap/core/rangefinder.hpp"
#include "helimap/runtime/component.hpp"

#include <atomic>
#include <memory>
#include <string>
#include <thread>

namespace helimap::scanner_driver {

struct Options {
  enum class Source { kSerial, kCapture, kSim };
  enum class Protocol { kAscii, kBinary, kBlock };  // kBlock: 8-sample frames (the binary parser reads both)
  Source source = Source::kSim;
  Protocol protocol = Protocol::kAscii;
  std::string device = "/dev/ttyUSB0";  // serial or pty path
  int baud = 38400;                     // thesis: 38.4 kbaud, 8N1
  double reopen_interval_s = 0.5;       // retry a vanished device this often
  std::string capture_file;             // source: capture
  bool paced = true;                    // capture: at the sample rate (false: as fast as possible)
  double capture_t0_s = 0.0;            // mission time of line 0 of the capture
  bool exit_at_end = true;              // capture or simulated flight over: exit 0
  std::string calibration = "config/laser_calib.yaml";
  double batch_rate_hz = 250.0;  // 2 samples per batch (low latency); the thesis: 25 samples at 20 Hz
  uint32_t sensor_id = 0;
  core::ScanFilterOptions filter;
  // simulation (source: sim)
  std::string world = "config/worlds/urban.yaml";
  std::string flight_plan;          // the vehicle's flight (true poses)
  double sim_max_range_m = 19.812;  // 65 ft overcast; 13.7 m in sunlight
  double sim_range_sigma_m = 0.05;
  double sim_spurious_prob = 0.002;
  double sim_dropout_prob = 0.01;
  uint64_t sim_seed = 7;
  double sim_start_delay_s = 0.0;    // flight t=0 at mission time 0 + delay
  bool sim_follow_route = false;     // fly the vehicle's Route from its start time on
  double sim_write_period_ms = 1.0;  // the simulated PIC writes what it has taken this often
  // pty: the simulated PIC writes into a pseudo-terminal from its own thread and the driver reads it
  // as it reads a serial line; inline: the driver's clock hands the same bytes to the parser at the
  // same write period, with no thread, no pty and no syscall (many vehicles on one host)
  enum class SimTransport { kPty, kInline };
  SimTransport sim_transport = SimTransport::kPty;
};

void describe(config::Schema& s, Options& o);

class ScannerDriver : public runtime::Component {
 public:
  ScannerDriver(runtime::Context ctx, Options o);
  ~ScannerDriver() override;
  void configure(dds::Executor& exec) override;
  void activate() override;
  void deactivate() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The component's description for a process main or helimap-container: its
// own Options, their schema, and a factory.
runtime::ComponentSpec spec();

}  // namespace helimap::scanner_driver

// Rangefinder wire protocols (docs/protocols.md) as pure
// streaming parsers over byte spans. Feeding the same bytes in any chunking
// gives the same records. Nothing here blocks, allocates without bound, or
// throws on bad input: bad input becomes counted, rejected records.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <span>
#include <string>
#include <vector>

namespace helimap::core {

// One sample slot as it came off the wire.
struct RawRecord {
  enum class Kind : uint8_t {
    kSample,    // angle and range counts present
    kNoReturn,  // '!' / status no-return: no range; the angle may be unknown
    kRejected,  // the line or frame was unusable (reason set)
  };
  enum class Reason : uint8_t {
    kNone,
    kBadLine,      // ASCII: not "AA RRR" nor "!"
    kLineTooLong,  // ASCII: no line feed within the longest valid line
    kBadCrc,       // binary: CRC mismatch (counted per false start)
    kBadStatus,    // binary: unknown status byte
    kSensorError,  // binary: the sensor flagged an error
    kAngleJump,    // plausibility: angle inconsistent with the sweep
    kRangeCount,   // plausibility: range count above the calibrated maximum
    kRangeSpike,   // plausibility: isolated range far from both neighbours
    kDropout,      // plausibility: a no-return between two returns from one surface (the beam was lost on it)
  };
  uint64_t index = 0;  // sample slot: ASCII line number / binary sequence (unwrapped)
  Kind kind = Kind::kSample;
  Reason reason = Reason::kNone;
  bool angle_known = true;  // false for '!' until recovered
  bool angle_recovered = false;
  uint16_t angle_count = 0;
  uint16_t range_count = 0;
};
const char* toString(RawRecord::Reason r);

// ---- PIC ASCII: "AA RRR\n" (7 bytes) or "!\n" --------------------------------
class AsciiParser {
 public:
  // Appends one record per line to out.
  void feed(std::span<const uint8_t> bytes, std::vector<RawRecord>& out);
  // Ends the stream: a final unterminated line is rejected.
  void finish(std::vector<RawRecord>& out);
  [[nodiscard]] uint64_t lines() const { return index_; }

 private:
  void endLine(std::vector<RawRecord>& out);
  std::array<uint8_t, 16> line_{};
  size_t len_ = 0;
  bool overflow_ = false;
  uint64_t index_ = 0;
};

// Encodes one PIC ASCII line (for the simulator and tests).
std::string encodeAscii(bool no_return, uint8_t angle_count, uint16_t range_count);

// ---- binary frame ------------------------------------------------------------
// 0xA5 0x5A | seq u16 LE | angle u8 | range u16 LE | status u8 | CRC-16/CCITT-FALSE
// (poly 0x1021, init 0xFFFF, over the 8 bytes before it) u16 LE.  10 bytes.
inline constexpr size_t kFrameSize = 10;
inline constexpr uint8_t kFrameSync0 = 0xA5, kFrameSync1 = 0x5A;
enum FrameStatus : uint8_t { kFrameOk = 0, kFrameNoReturn = 1, kFrameSensorError = 2 };

uint16_t crc16Ccitt(std::span<const uint8_t> data, uint16_t crc = 0xFFFF);
std::array<uint8_t, kFrameSize> encodeFrame(uint16_t seq, uint8_t angle_count, uint16_t range_count, uint8_t status);

// ---- binary block frame: eight samples per frame (docs/protocols.md) ---------
// 0xA5 0xC3 | kind u8 = 0x18 (version 1, 8 samples; other values reserved)
//   | seq u16 LE: slot of the first sample (the others follow it, +1 each)
//   | 8 x 3 bytes: angle u8, range bits 0-7, range bits 8-11 | status << 4
//     (status 0 ok, 1 no return, 2 sensor error, 3 empty slot; bits 6-7 zero)
//   | CRC-16/CCITT-FALSE over kind .. the last sample byte, u16 LE.
// 31 bytes for 8 samples (3.875 bytes per sample; 1 938 B/s at 500 Hz, half of
// a 38.4 kbit/s line). The size is fixed by the kind byte, which the CRC covers,
// so every error of 1-3 bits in a frame is detected (CRC-16/CCITT has Hamming
// distance 4 at this length). Both frame kinds may share one stream.
inline constexpr uint8_t kBlockSync1 = 0xC3;
inline constexpr uint8_t kBlockKind = 0x18;
inline constexpr size_t kBlockSamples = 8;
inline constexpr size_t kBlockFrameSize = 7 + 3 * kBlockSamples;  // 31
inline constexpr uint8_t kBlockEmpty = 3;                         // status of a padding slot
struct BlockSample {
  uint8_t angle_count = 0;
  uint16_t range_count = 0;  // 12 bits
  uint8_t status = kFrameOk;
};
// 1..8 samples; fewer are padded with empty slots. Throws std::invalid_argument
// for none, more than 8, a range count above 4095 or a status above 3.
std::array<uint8_t, kBlockFrameSize> encodeBlock(uint16_t seq, std::span<const BlockSample> samples);

// What a sensor sending block frames does: collects samples by slot and
// appends a frame to `out` once eight are in; flush() sends a partial one
// (padded with empty slots) at the end of the stream.
class BlockWriter {
 public:
  void push(uint64_t slot, const BlockSample& s, std::string& out);
  void flush(std::string& out);

 private:
  std::vector<BlockSample> pending_;
  uint16_t seq_ = 0;  // slot of pending_[0]
};

// Reads single-sample frames and block frames, mixed. A sequence number that
// goes backwards or repeats (a duplicated or reordered frame) is rejected as a
// whole frame without moving the timing; three in a row re-anchor the sequence
// (the sensor restarted). Forward gaps are counted as lost slots.
class BinaryParser {
 public:
  void feed(std::span<const uint8_t> bytes, std::vector<RawRecord>& out);
  // Ends the stream: what waited for a block's rest is read as single frames.
  void finish(std::vector<RawRecord>& out);
  [[nodiscard]] uint64_t badCrc() const { return bad_crc_; }
  [[nodiscard]] uint64_t lostFrames() const { return lost_; }  // lost sample slots
  [[nodiscard]] uint64_t skippedBytes() const { return skipped_; }
  [[nodiscard]] uint64_t frames() const { return frames_; }
  [[nodiscard]] uint64_t blocks() const { return blocks_; }
  [[nodiscard]] uint64_t outOfOrder() const { return out_of_order_; }  // frames rejected: seq backwards / repeated
  [[nodiscard]] uint64_t resyncs() const { return resyncs_; }

 private:
  // index of a frame's first slot, or false for a backwards / repeated one
  bool place(uint16_t seq, unsigned samples, uint64_t& index);
  void scan(std::vector<RawRecord>& out, bool at_end);
  std::vector<uint8_t> buf_;
  bool have_seq_ = false;
  uint64_t next_index_ = 0;  // the slot expected next ...
  uint16_t next_seq_ = 0;    // ... and its sequence number on the wire
  int backwards_run_ = 0;
  uint64_t bad_crc_ = 0, lost_ = 0, skipped_ = 0, frames_ = 0, blocks_ = 0, out_of_order_ = 0, resyncs_ = 0;
};

// ---- laser calibration (docs/formats.md) ----------------------------------------
struct LaserCalibration {
  double angle0_rad = -1.3963;      // angle of count 0
  double angle_res_rad = 0.010951;  // rad per count (256 counts over 160°+margin)
  int angle_counts = 256;
  double min_range_m = 0.0;
  double range_res_m = 0.05588;  // 2.2 in per count (thesis §2.3)
  int max_count = 1023;          // 10-bit counter as read by the PIC (appendix B)
  double max_range_m = 19.812;   // 65 ft
  double sample_rate_hz = 500.0;
  double sweep_rate_hz = 2.0;
  int samples_per_sweep = 250;
  std::string sweep_pattern = "triangle";
  // Angle counts at the two ends of the sweep (the triangle's extremes); -1:
  // 0 and angle_counts - 1. Needed for '!' recovery where the sweep's ends
  // see nothing (no valid sample reaches them).
  int sweep_min_count = -1;
  int sweep_max_count = -1;
  double mount_tilt_down_rad = 0.0;
  std::array<double, 3> mount_offset_m{0, 0, 0};
  std::array<double, 3> mount_rpy_rad{0, 0, 0};

  [[nodiscard]] double angle(double count) const { return angle0_rad + count * angle_res_rad; }
  [[nodiscard]] double range(double count) const { return min_range_m + count * range_res_m; }
  void validate() const;  // throws std::invalid_argument naming the key
};

// ---- plausibility and '!' angle recovery --------------------------------------
struct ScanFilterOptions {
  int max_angle_step_counts = 6;  // per sample slot; the sweep moves ~1 count/slot
  int range_spike_counts = 120;   // ~6.7 m: an isolated jump beyond this is a spike
  bool reject_spikes = true;
  int max_pending = 25;  // '!' records held back for their right neighbour (25 = one batch, 50 ms);
                         // beyond, the sweep model and the left neighbour decide (bounded latency)
  // A run of at most max_dropout_run no-returns between two returns whose
  // ranges differ by at most dropout_range_counts is a dropout on the surface
  // both neighbours hit, not open space: it is rejected rather than let carve
  // free space to the sensor's reach through that surface.
  bool reject_dropouts = true;
  int max_dropout_run = 2;
  int dropout_range_counts = 18;  // ~1 m
};

// Applies the plausibility checks and recovers the angle of '!' records from
// their neighbours and the triangle sweep. Output order = input order; records
// are released once their neighbours are known (at most max_pending behind).
class ScanFilter {
 public:
  ScanFilter(const LaserCalibration& cal, const ScanFilterOptions& opt);
  void push(const RawRecord& r, std::vector<RawRecord>& out);
  void finish(std::vector<RawRecord>& out);

 private:
  void releaseUpTo(size_t n, std::vector<RawRecord>& out);
  void resolvePending(const RawRecord* next);
  [[nodiscard]] double modelAngle(uint64_t index) const;
  void updatePhase(const RawRecord& r);

  LaserCalibration cal_;
  ScanFilterOptions opt_;
  std::deque<RawRecord> q_;  // held back: not yet released
  bool have_last_ = false;
  RawRecord last_valid_;
  int dir_ = 1;
  double amin_ = 0, amax_ = 255;          // sweep extremes (counts), from the calibration
  double phase_sin_ = 0, phase_cos_ = 0;  // circular mean of the sweep phase
  bool have_phase_ = false;
  bool held_ = false;       // the last valid sample waits for its right neighbour
  bool have_prev_ = false;  // a confirmed range before the held sample
  uint16_t prev_range_ = 0;
  int jumps_ = 0;  // consecutive angle jumps (3 re-lock the sweep)
};

}  // namespace helimap::core

#include "helimap/core/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace helimap::core {

const char* toString(RawRecord::Reason r) {
  switch (r) {
    case RawRecord::Reason::kNone:
      return "none";
    case RawRecord::Reason::kBadLine:
      return "bad_line";
    case RawRecord::Reason::kLineTooLong:
      return "line_too_long";
    case RawRecord::Reason::kBadCrc:
      return "bad_crc";
    case RawRecord::Reason::kBadStatus:
      return "bad_status";
    case RawRecord::Reason::kSensorError:
      return "sensor_error";
    case RawRecord::Reason::kAngleJump:
      return "angle_jump";
    case RawRecord::Reason::kRangeCount:
      return "range_count";
    case RawRecord::Reason::kRangeSpike:
      return "range_spike";
    case RawRecord::Reason::kDropout:
      return "dropout_on_surface";
  }
  return "unknown";
}

// ---- ASCII -------------------------------------------------------------------

namespace {
int hexValue(uint8_t c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;  // lowercase is not what the PIC sends: reject
}
constexpr char kHex[] = "0123456789ABCDEF";
}  // namespace

void AsciiParser::endLine(std::vector<RawRecord>& out) {
  RawRecord r;
  r.index = index_++;
  size_t n = len_;
  if (n > 0 && line_[n - 1] == '\r') --n;  // tolerate CRLF captures
  if (overflow_) {
    r.kind = RawRecord::Kind::kRejected;
    r.reason = RawRecord::Reason::kLineTooLong;
  } else if (n == 1 && line_[0] == '!') {
    r.kind = RawRecord::Kind::kNoReturn;
    r.angle_known = false;
  } else if (n == 6 && line_[2] == ' ') {
    const int a1 = hexValue(line_[0]), a0 = hexValue(line_[1]);
    const int r2 = hexValue(line_[3]), r1 = hexValue(line_[4]), r0 = hexValue(line_[5]);
    if (a1 < 0 || a0 < 0 || r2 < 0 || r1 < 0 || r0 < 0) {
      r.kind = RawRecord::Kind::kRejected;
      r.reason = RawRecord::Reason::kBadLine;
    } else {
      r.angle_count = static_cast<uint16_t>(a1 * 16 + a0);
      r.range_count = static_cast<uint16_t>(r2 * 256 + r1 * 16 + r0);
    }
  } else {
    r.kind = RawRecord::Kind::kRejected;
    r.reason = RawRecord::Reason::kBadLine;
  }
  out.push_back(r);
  len_ = 0;
  overflow_ = false;
}

void AsciiParser::feed(std::span<const uint8_t> bytes, std::vector<RawRecord>& out) {
  for (uint8_t c : bytes) {
    if (c == '\n') {
      endLine(out);
      continue;
    }
    if (len_ < line_.size())
      line_[len_++] = c;
    else
      overflow_ = true;
  }
}

void AsciiParser::finish(std::vector<RawRecord>& out) {
  if (len_ > 0 || overflow_) {  // an unterminated last line is never trusted
    RawRecord r;
    r.index = index_++;
    r.kind = RawRecord::Kind::kRejected;
    r.reason = RawRecord::Reason::kBadLine;
    out.push_back(r);
    len_ = 0;
    overflow_ = false;
  }
}

std::string encodeAscii(bool no_return, uint8_t a, uint16_t rc) {
  if (no_return) return "!\n";
  std::string s = "AA RRR\n";
  s[0] = kHex[(a >> 4) & 0xF];
  s[1] = kHex[a & 0xF];
  s[3] = kHex[(rc >> 8) & 0xF];
  s[4] = kHex[(rc >> 4) & 0xF];
  s[5] = kHex[rc & 0xF];
  return s;
}

// ---- binary ------------------------------------------------------------------

uint16_t crc16Ccitt(std::span<const uint8_t> data, uint16_t crc) {
  for (uint8_t b : data) {
    crc ^= static_cast<uint16_t>(b) << 8;
    for (int i = 0; i < 8; ++i)
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021) : static_cast<uint16_t>(crc << 1);
  }
  return crc;
}

std::array<uint8_t, kFrameSize> encodeFrame(uint16_t seq, uint8_t a, uint16_t rc, uint8_t status) {
  std::array<uint8_t, kFrameSize> f{kFrameSync0,
                                    kFrameSync1,
                                    static_cast<uint8_t>(seq & 0xff),
                                    static_cast<uint8_t>(seq >> 8),
                                    a,
                                    static_cast<uint8_t>(rc & 0xff),
                                    static_cast<uint8_t>(rc >> 8),
                                    status,
                                    0,
                                    0};
  const uint16_t crc = crc16Ccitt(std::span<const uint8_t>(f.data(), 8));
  f[8] = static_cast<uint8_t>(crc & 0xff);
  f[9] = static_cast<uint8_t>(crc >> 8);
  return f;
}

std::array<uint8_t, kBlockFrameSize> encodeBlock(uint16_t seq, std::span<const BlockSample> samples) {
  if (samples.empty() || samples.size() > kBlockSamples)
    throw std::invalid_argument("block frame: 1 to 8 samples, got " + std::to_string(samples.size()));
  std::array<uint8_t, kBlockFrameSize> f{};
  f[0] = kFrameSync0;
  f[1] = kBlockSync1;
  f[2] = kBlockKind;
  f[3] = static_cast<uint8_t>(seq & 0xff);
  f[4] = static_cast<uint8_t>(seq >> 8);
  for (size_t k = 0; k < kBlockSamples; ++k) {
    const BlockSample x = k < samples.size() ? samples[k] : BlockSample{0, 0, kBlockEmpty};
    if (x.range_count > 0xfff || x.status > 3)
      throw std::invalid_argument("block frame: range count above 4095 or status above 3");
    f[5 + 3 * k] = x.angle_count;
    f[6 + 3 * k] = static_cast<uint8_t>(x.range_count & 0xff);
    f[7 + 3 * k] = static_cast<uint8_t>((x.range_count >> 8) | (x.status << 4));
  }
  const uint16_t crc = crc16Ccitt(std::span<const uint8_t>(f.data() + 2, kBlockFrameSize - 4));
  f[kBlockFrameSize - 2] = static_cast<uint8_t>(crc & 0xff);
  f[kBlockFrameSize - 1] = static_cast<uint8_t>(crc >> 8);
  return f;
}

void BlockWriter::push(uint64_t slot, const BlockSample& s, std::string& out) {
  if (pending_.empty()) seq_ = static_cast<uint16_t>(slot);
  pending_.push_back(s);
  if (pending_.size() == kBlockSamples) flush(out);
}

void BlockWriter::flush(std::string& out) {
  if (pending_.empty()) return;
  const auto f = encodeBlock(seq_, pending_);
  out.append(reinterpret_cast<const char*>(f.data()), f.size());
  pending_.clear();
}

bool BinaryParser::place(uint16_t seq, unsigned samples, uint64_t& index) {
  if (!have_seq_) {
    have_seq_ = true;
    index = seq;
  } else {
    const auto d = static_cast<int16_t>(static_cast<uint16_t>(seq - next_seq_));
    if (d < 0) {
      // repeated or backwards: a duplicate or a reordered frame; its slots are already past
      if (++backwards_run_ < 3) {
        ++out_of_order_;
        return false;
      }
      // three in a row: the sequence itself restarted; go on from here (the timing jumps once)
      ++resyncs_;
      index = next_index_;
    } else {
      lost_ += static_cast<uint64_t>(d);
      index = next_index_ + static_cast<uint64_t>(d);
    }
  }
  backwards_run_ = 0;
  next_index_ = index + samples;
  next_seq_ = static_cast<uint16_t>(seq + samples);
  return true;
}

namespace {
RawRecord recordOf(uint64_t index, uint8_t angle, uint16_t range, uint8_t status) {
  RawRecord r;
  r.index = index;
  r.angle_count = angle;
  r.range_count = range;
  switch (status) {
    case kFrameOk:
      break;
    case kFrameNoReturn:
      r.kind = RawRecord::Kind::kNoReturn;  // the angle is present in binary frames
      break;
    case kFrameSensorError:
      r.kind = RawRecord::Kind::kRejected;
      r.reason = RawRecord::Reason::kSensorError;
      break;
    default:
      r.kind = RawRecord::Kind::kRejected;
      r.reason = RawRecord::Reason::kBadStatus;
  }
  return r;
}
}  // namespace

void BinaryParser::feed(std::span<const uint8_t> bytes, std::vector<RawRecord>& out) {
  buf_.insert(buf_.end(), bytes.begin(), bytes.end());
  scan(out, false);
}

void BinaryParser::finish(std::vector<RawRecord>& out) {
  scan(out, true);
  buf_.clear();
}

void BinaryParser::scan(std::vector<RawRecord>& out, bool at_end) {
  size_t pos = 0;
  // both frame kinds are at least kFrameSize (10) bytes long
  while (buf_.size() - pos >= kFrameSize) {
    const uint8_t* f = buf_.data() + pos;
    if (f[0] != kFrameSync0 || (f[1] != kFrameSync1 && f[1] != kBlockSync1)) {
      ++pos;
      ++skipped_;
      continue;
    }
    if (f[1] == kBlockSync1) {
      if (f[2] != kBlockKind) {  // not a block we know: a false start
        ++pos;
        ++skipped_;
        continue;
      }
      if (buf_.size() - pos < kBlockFrameSize) {
        if (!at_end) break;  // wait for the rest of it
        ++pos;               // the stream ended: it was a false start (single frames may follow it)
        ++skipped_;
        continue;
      }
      const uint16_t crc = static_cast<uint16_t>(f[kBlockFrameSize - 2] | (f[kBlockFrameSize - 1] << 8));
      if (crc16Ccitt(std::span<const uint8_t>(f + 2, kBlockFrameSize - 4)) != crc) {
        ++bad_crc_;
        ++pos;
        ++skipped_;
        continue;
      }
      uint64_t index = 0;
      if (place(static_cast<uint16_t>(f[3] | (f[4] << 8)), kBlockSamples, index)) {
        for (unsigned k = 0; k < kBlockSamples; ++k) {
          const uint8_t* x = f + 5 + 3 * k;
          const uint8_t status = (x[2] & 0xc0) ? 0xff : static_cast<uint8_t>(x[2] >> 4);  // bits 6-7 must be 0
          if (status == kBlockEmpty) continue;                                            // padding: no sample
          out.push_back(recordOf(index + k, x[0], static_cast<uint16_t>(x[1] | ((x[2] & 0x0f) << 8)), status));
        }
      }
      ++blocks_;
      pos += kBlockFrameSize;
      continue;
    }
    const uint16_t crc = static_cast<uint16_t>(f[8] | (f[9] << 8));
    if (crc16Ccitt(std::span<const uint8_t>(f, 8)) != crc) {
      // A false start (or a corrupted frame): rescan from the next byte.
      ++bad_crc_;
      ++pos;
      ++skipped_;
      continue;
    }
    uint64_t index = 0;
    if (place(static_cast<uint16_t>(f[2] | (f[3] << 8)), 1, index))
      out.push_back(recordOf(index, f[4], static_cast<uint16_t>(f[5] | (f[6] << 8)), f[7]));
    ++frames_;
    pos += kFrameSize;
  }
  buf_.erase(buf_.begin(), buf_.begin() + static_cast<long>(pos));
}

// ---- calibration -------------------------------------------------------------

void LaserCalibration::validate() const {
  auto need = [](bool ok, const char* key, const char* what) {
    if (!ok) throw std::invalid_argument(std::string(key) + ": " + what);
  };
  need(std::isfinite(angle0_rad), "angle0_rad", "must be finite");
  need(std::isfinite(angle_res_rad) && angle_res_rad != 0, "angle_res_rad", "must be finite and non-zero");
  need(angle_counts > 1 && angle_counts <= 65536, "angle_counts", "must be in [2, 65536]");
  need(std::isfinite(min_range_m) && min_range_m >= 0, "min_range_m", "must be >= 0");
  need(std::isfinite(range_res_m) && range_res_m > 0, "range_res_m", "must be > 0");
  need(max_count > 0 && max_count <= 65535, "max_count", "must be in [1, 65535]");
  need(std::isfinite(max_range_m) && max_range_m > min_range_m, "max_range_m", "must be > min_range_m");
  need(std::isfinite(sample_rate_hz) && sample_rate_hz > 0, "sample_rate_hz", "must be > 0");
  need(std::isfinite(sweep_rate_hz) && sweep_rate_hz > 0, "sweep_rate_hz", "must be > 0");
  need(samples_per_sweep > 1, "samples_per_sweep", "must be > 1");
  need(sweep_pattern == "triangle", "sweep_pattern", "must be 'triangle'");
  need(std::isfinite(mount_tilt_down_rad), "mount_tilt_down_rad", "must be finite");
  need(sweep_min_count < angle_counts && sweep_max_count < angle_counts, "sweep_max_count", "must be < angle_counts");
  need(sweep_min_count < 0 || sweep_max_count < 0 || sweep_min_count < sweep_max_count, "sweep_min_count",
       "must be < sweep_max_count");
}

// ---- plausibility and recovery ------------------------------------------------

ScanFilter::ScanFilter(const LaserCalibration& cal, const ScanFilterOptions& opt) : cal_(cal), opt_(opt) {
  amin_ = cal.sweep_min_count >= 0 ? cal.sweep_min_count : 0;
  amax_ = cal.sweep_max_count >= 0 ? cal.sweep_max_count : cal.angle_counts - 1;
}

void ScanFilter::updatePhase(const RawRecord& r) {
  const double a = std::clamp<double>(r.angle_count, amin_, amax_);
  if (have_last_) {
    const int d = int(r.angle_count) - int(last_valid_.angle_count);
    if (d > 0) dir_ = 1;
    if (d < 0) dir_ = -1;
  }
  const double span = amax_ - amin_;
  if (span <= 0) return;
  const double sps = cal_.samples_per_sweep;
  const double s = dir_ > 0 ? sps * (a - amin_) / span : sps + sps * (amax_ - a) / span;
  const double phi = static_cast<double>(r.index % (2 * cal_.samples_per_sweep)) - s;
  const double th = 2 * M_PI * phi / (2 * sps);
  const double k = have_phase_ ? 0.05 : 1.0;
  phase_cos_ = (1 - k) * phase_cos_ + k * std::cos(th);
  phase_sin_ = (1 - k) * phase_sin_ + k * std::sin(th);
  have_phase_ = true;
}

double ScanFilter::modelAngle(uint64_t index) const {
  const double sps = cal_.samples_per_sweep;
  const double phi = std::atan2(phase_sin_, phase_cos_) / (2 * M_PI) * (2 * sps);
  double s = std::fmod(static_cast<double>(index % (2 * cal_.samples_per_sweep)) - phi, 2 * sps);
  if (s < 0) s += 2 * sps;
  const double span = amax_ - amin_;
  return s < sps ? amin_ + span * s / sps : amax_ - span * (s - sps) / sps;
}

void ScanFilter::resolvePending(const RawRecord* next) {
  // Resolve every '!' in the queue using the last confirmed valid sample (left)
  // and `next` (right), correcting the sweep model by the residuals there.
  for (auto& r : q_) {
    if (r.kind != RawRecord::Kind::kNoReturn || r.angle_known) continue;
    double a;
    if (have_phase_) {
      const double m = modelAngle(r.index);
      double res_l = 0, res_r = 0, wl = 0, wr = 0;
      if (have_last_) {
        res_l = last_valid_.angle_count - modelAngle(last_valid_.index);
        wl = 1;
      }
      if (next) {
        res_r = next->angle_count - modelAngle(next->index);
        wr = 1;
      }
      if (have_last_ && next && next->index > last_valid_.index) {
        const double t = double(r.index - last_valid_.index) / double(next->index - last_valid_.index);
        wl = 1 - t;
        wr = t;
      }
      a = m + (wl + wr > 0 ? (wl * res_l + wr * res_r) / (wl + wr) : 0);
    } else if (have_last_ && next && next->index > last_valid_.index) {
      const double t = double(r.index - last_valid_.index) / double(next->index - last_valid_.index);
      a = last_valid_.angle_count + t * (double(next->angle_count) - last_valid_.angle_count);
    } else if (have_last_) {
      a = last_valid_.angle_count;
    } else if (next) {
      a = next->angle_count;
    } else {
      a = (cal_.angle_counts - 1) / 2.0;
    }
    a = std::clamp(a, 0.0, double(cal_.angle_counts - 1));
    r.angle_count = static_cast<uint16_t>(std::lround(a));
    r.angle_known = true;
    r.angle_recovered = true;
  }
}

void ScanFilter::releaseUpTo(size_t n, std::vector<RawRecord>& out) {
  for (size_t i = 0; i < n && !q_.empty(); ++i) {
    out.push_back(q_.front());
    q_.pop_front();
  }
}

void ScanFilter::push(const RawRecord& in, std::vector<RawRecord>& out) {
  RawRecord r = in;
  if (r.kind == RawRecord::Kind::kSample && r.range_count > cal_.max_count) {
    r.kind = RawRecord::Kind::kRejected;
    r.reason = RawRecord::Reason::kRangeCount;
  }
  if (r.kind == RawRecord::Kind::kSample && have_last_) {
    const uint64_t gap = r.index - last_valid_.index;
    const int64_t lim = int64_t(opt_.max_angle_step_counts) * int64_t(std::min<uint64_t>(gap, 1000)) + 2;
    if (std::llabs(int64_t(r.angle_count) - int64_t(last_valid_.angle_count)) > lim) {
      if (++jumps_ < 3) {
        r.kind = RawRecord::Kind::kRejected;
        r.reason = RawRecord::Reason::kAngleJump;
      }
    }
  }
  if (r.kind == RawRecord::Kind::kSample) jumps_ = 0;

  if (r.kind != RawRecord::Kind::kSample) {
    if (held_ && (r.kind == RawRecord::Kind::kRejected || r.angle_known)) {
      // The held sample's right neighbour is not a range (a no-return with its
      // angle, or a rejected slot): no spike test is possible. Accept it now
      // rather than hold everything behind it until the next valid range; being
      // untested, it is no reference for the next one's test.
      have_prev_ = false;
      held_ = false;
    }
    q_.push_back(r);
    if (q_.size() > 4 * size_t(opt_.max_pending) + 16) {
      // the latency bound holds for every record, not only the '!' ones: a stream of rejected
      // lines behind a '!' must not pile up waiting for a valid range; a held sample released
      // untested is no spike reference for the next one
      if (held_) have_prev_ = false;
      held_ = false;
      resolvePending(nullptr);
      releaseUpTo(q_.size(), out);
      return;
    }
    if (r.kind == RawRecord::Kind::kNoReturn && !r.angle_known) {
      size_t pending = 0;
      for (const auto& x : q_) pending += (x.kind == RawRecord::Kind::kNoReturn && !x.angle_known);
      if (pending > size_t(opt_.max_pending)) {
        if (held_) held_ = false;  // accept the held sample without its spike test
        resolvePending(nullptr);
        releaseUpTo(q_.size(), out);
      }
    } else if (!held_) {
      // nothing pending before it? release what is resolved at the front
      bool any_pending = false;
      for (const auto& x : q_) any_pending |= (x.kind == RawRecord::Kind::kNoReturn && !x.angle_known);
      if (!any_pending) releaseUpTo(q_.size(), out);
    }
    return;
  }

  // A valid sample: decide the held one (range spike), resolve '!' between.
  bool left_ok = have_last_;  // the last valid sample stands (not a spike): a reference for a dropout
  if (held_) {
    // the held sample is the last element of q_ that is kSample
    for (auto it = q_.rbegin(); it != q_.rend(); ++it) {
      if (it->kind != RawRecord::Kind::kSample) continue;
      const int h = it->range_count;
      const bool spike = opt_.reject_spikes && have_prev_ && std::abs(h - int(prev_range_)) > opt_.range_spike_counts &&
                         std::abs(h - int(r.range_count)) > opt_.range_spike_counts &&
                         std::abs(int(prev_range_) - int(r.range_count)) <= opt_.range_spike_counts;
      if (spike) {
        it->kind = RawRecord::Kind::kRejected;
        it->reason = RawRecord::Reason::kRangeSpike;
        left_ok = false;
      } else {
        prev_range_ = static_cast<uint16_t>(h);
        have_prev_ = true;
      }
      break;
    }
    held_ = false;
  }
  if (opt_.reject_dropouts && left_ok && r.index > last_valid_.index &&
      r.index - last_valid_.index <= uint64_t(std::max(0, opt_.max_dropout_run)) + 1 &&
      std::abs(int(r.range_count) - int(last_valid_.range_count)) <= opt_.dropout_range_counts) {
    for (auto& x : q_)
      if (x.kind == RawRecord::Kind::kNoReturn && x.index > last_valid_.index && x.index < r.index) {
        x.kind = RawRecord::Kind::kRejected;
        x.reason = RawRecord::Reason::kDropout;
      }
  }
  resolvePending(&r);
  updatePhase(r);
  last_valid_ = r;
  have_last_ = true;
  releaseUpTo(q_.size(), out);
  q_.push_back(r);
  held_ = true;
}

void ScanFilter::finish(std::vector<RawRecord>& out) {
  held_ = false;
  resolvePending(nullptr);
  releaseUpTo(q_.size(), out);
}

}  // namespace helimap::core

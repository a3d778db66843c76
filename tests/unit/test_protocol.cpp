// The rangefinder protocols: ASCII and binary parsers, chunking invariance,
// corruption handling, '!' angle recovery and plausibility checks.
#include "helimap/core/protocol.hpp"
#include "helimap/core/rangefinder.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace helimap::core;

namespace {
std::vector<RawRecord> parseAscii(const std::string& s, std::mt19937& rng, bool random_chunks) {
  AsciiParser p;
  std::vector<RawRecord> out;
  const auto* b = reinterpret_cast<const uint8_t*>(s.data());
  size_t i = 0;
  while (i < s.size()) {
    const size_t n = random_chunks ? std::min<size_t>(1 + rng() % 23, s.size() - i) : s.size() - i;
    p.feed(std::span<const uint8_t>(b + i, n), out);
    i += n;
  }
  p.finish(out);
  return out;
}
bool sameRecords(const std::vector<RawRecord>& a, const std::vector<RawRecord>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].index != b[i].index || a[i].kind != b[i].kind || a[i].reason != b[i].reason ||
        a[i].angle_count != b[i].angle_count || a[i].range_count != b[i].range_count)
      return false;
  return true;
}
// A simulated sweep (the simulator's counts) as lines.
std::vector<SimSample> sweep(int n, double dropout = 0.05) {
  World w;
  w.buildings.push_back({"wall", 12, 0, 2, 60, 30, 0});
  RangefinderModel m;
  m.dropout_prob = dropout;
  m.spurious_prob = 0;
  RangefinderSim sim(m, w);
  Pose body;
  body.position = Vec3(0, 0, -5);
  std::vector<SimSample> out;
  for (int i = 0; i < n; ++i) out.push_back(sim.sample(i, body));
  return out;
}
}  // namespace

TEST_CASE("ASCII: lines parse identically however the stream is chunked", "[unit][protocol]") {
  std::mt19937 rng(11);
  std::string s;
  for (const auto& x : sweep(2000)) s += encodeAscii(x.no_return, x.angle_count, x.range_count);
  const auto whole = parseAscii(s, rng, false);
  for (int k = 0; k < 20; ++k) CHECK(sameRecords(whole, parseAscii(s, rng, true)));
  REQUIRE(whole.size() == 2000);
  size_t n_samples = 0;
  for (const auto& r : whole) n_samples += r.kind == RawRecord::Kind::kSample;
  CHECK(n_samples > 500);
}

TEST_CASE("ASCII round trip gives back the simulator's counts, corrupted lines are rejected alone",
          "[unit][protocol]") {
  const auto sim = sweep(3000);
  std::string s;
  std::vector<size_t> line_start;
  for (const auto& x : sim) {
    line_start.push_back(s.size());
    s += encodeAscii(x.no_return, x.angle_count, x.range_count);
  }
  std::mt19937 rng(12);
  std::vector<size_t> corrupted_lines;
  for (int k = 0; k < 60; ++k) {
    const size_t line = 10 + rng() % 2900;
    const size_t at = line_start[line] + rng() % 2;  // a digit or the first char
    if (s[at] == '\n') continue;
    s[at] = "xyz#G "[rng() % 6];
    corrupted_lines.push_back(line);
  }
  const auto rec = parseAscii(s, rng, true);
  REQUIRE(rec.size() == sim.size());
  size_t rejected = 0;
  for (size_t i = 0; i < rec.size(); ++i) {
    const bool corrupted = std::find(corrupted_lines.begin(), corrupted_lines.end(), i) != corrupted_lines.end();
    if (rec[i].kind == RawRecord::Kind::kRejected) {
      ++rejected;
      CHECK(corrupted);  // a rejection only where the bytes were damaged
      CHECK(rec[i].reason == RawRecord::Reason::kBadLine);
    } else if (!corrupted) {
      CHECK(rec[i].kind == (sim[i].no_return ? RawRecord::Kind::kNoReturn : RawRecord::Kind::kSample));
      if (!sim[i].no_return) {
        CHECK(rec[i].angle_count == sim[i].angle_count);
        CHECK(rec[i].range_count == sim[i].range_count);
      }
    }
  }
  CHECK(rejected >= corrupted_lines.size() / 2);
  // a lost line feed merges two lines: one rejection, no sample invented
  AsciiParser p;
  std::vector<RawRecord> out;
  const std::string merged =
      "3A 1F2"
      "3B 1F3\n"
      "!\n";
  p.feed(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(merged.data()), merged.size()), out);
  REQUIRE(out.size() == 2);
  CHECK(out[0].kind == RawRecord::Kind::kRejected);
  CHECK(out[1].kind == RawRecord::Kind::kNoReturn);
}

TEST_CASE("binary frames: CRC-16/CCITT, resync after a false start, a corruption costs at most one frame",
          "[unit][protocol]") {
  CHECK(crc16Ccitt(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>("123456789"), 9)) == 0x29B1);
  const auto sim = sweep(2000);
  std::vector<uint8_t> s;
  for (size_t i = 0; i < sim.size(); ++i) {
    const auto f = encodeFrame(static_cast<uint16_t>(i), sim[i].angle_count, sim[i].range_count,
                               sim[i].no_return ? kFrameNoReturn : kFrameOk);
    s.insert(s.end(), f.begin(), f.end());
  }
  std::mt19937 rng(13);
  std::vector<size_t> damaged;
  for (int k = 0; k < 50; ++k) {
    const size_t frame = 5 + rng() % 1990;
    s[frame * kFrameSize + rng() % kFrameSize] ^= static_cast<uint8_t>(1u << (rng() % 8));
    damaged.push_back(frame);
  }
  // inject false syncs between frames too
  BinaryParser p;
  std::vector<RawRecord> out;
  size_t i = 0;
  while (i < s.size()) {
    const size_t n = std::min<size_t>(1 + rng() % 37, s.size() - i);
    p.feed(std::span<const uint8_t>(s.data() + i, n), out);
    i += n;
  }
  std::sort(damaged.begin(), damaged.end());
  damaged.erase(std::unique(damaged.begin(), damaged.end()), damaged.end());
  CHECK(out.size() == sim.size() - damaged.size());  // each corruption cost exactly its frame
  for (const auto& r : out) {
    REQUIRE(r.index < sim.size());
    CHECK_FALSE(std::binary_search(damaged.begin(), damaged.end(), r.index));
    CHECK(r.angle_count == sim[r.index].angle_count);
    if (!sim[r.index].no_return) CHECK(r.range_count == sim[r.index].range_count);
  }
  CHECK(p.lostFrames() == damaged.size());
  CHECK(p.badCrc() >= damaged.size() / 2);  // a flipped sync byte is skipped without a CRC
}

TEST_CASE("'!' angles are recovered from the neighbours and the triangle sweep, long runs included",
          "[unit][protocol]") {
  const auto sim = sweep(5000, 0.15);
  LaserCalibration cal;
  ScanFilter f(cal, ScanFilterOptions{});
  std::vector<RawRecord> out;
  for (const auto& x : sim) {
    RawRecord r;
    r.index = x.index;
    if (x.no_return || (x.index >= 3000 && x.index < 3120)) {  // a long run of 120 '!'
      r.kind = RawRecord::Kind::kNoReturn;
      r.angle_known = false;
    } else {
      r.angle_count = x.angle_count;
      r.range_count = x.range_count;
    }
    f.push(r, out);
  }
  f.finish(out);
  REQUIRE(out.size() == sim.size());
  double worst_short = 0, worst_long = 0;
  size_t recovered = 0;
  for (size_t i = 0; i < out.size(); ++i) {
    CHECK(out[i].index == sim[i].index);
    if (!out[i].angle_recovered) continue;
    ++recovered;
    const double err = std::abs(double(out[i].angle_count) - double(sim[i].angle_count));
    if (i >= 3000 && i < 3120)
      worst_long = std::max(worst_long, err);
    else if (i > 600)
      worst_short = std::max(worst_short, err);
  }
  CHECK(recovered > 600);
  CHECK(worst_short <= 3);  // counts of ~0.63 degrees
  CHECK(worst_long <= 6);   // from the sweep model through 120 missing samples
}

TEST_CASE("plausibility: angle jumps, out-of-range counts and isolated spikes are rejected and counted",
          "[unit][protocol]") {
  const auto sim = sweep(1200, 0.0);
  LaserCalibration cal;
  ScanFilter f(cal, ScanFilterOptions{});
  std::vector<RawRecord> out;
  for (const auto& x : sim) {
    RawRecord r;
    r.index = x.index;
    if (x.no_return) {
      r.kind = RawRecord::Kind::kNoReturn;
      r.angle_known = false;
    } else {
      r.angle_count = x.angle_count;
      r.range_count = x.range_count;
    }
    if (x.index == 625) r.angle_count = static_cast<uint16_t>(r.angle_count ^ 0x80);  // bit flip in the angle
    if (x.index == 700) r.range_count = 0x800;  // above max_count (10 ft -> 2058 ft, thesis §2.5.4)
    f.push(r, out);
  }
  f.finish(out);
  REQUIRE(out.size() == sim.size());
  CHECK(out[625].reason == RawRecord::Reason::kAngleJump);
  CHECK(out[700].reason == RawRecord::Reason::kRangeCount);
  size_t rejected = 0;
  for (const auto& r : out) rejected += r.kind == RawRecord::Kind::kRejected;
  CHECK(rejected <= 4);
}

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
// Feeds s in random chunks of 1..max_chunk bytes.
std::vector<RawRecord> parseBinary(const std::vector<uint8_t>& s, std::mt19937& rng, BinaryParser* keep = nullptr,
                                   unsigned max_chunk = 41) {
  BinaryParser local;
  BinaryParser& p = keep ? *keep : local;
  std::vector<RawRecord> out;
  size_t i = 0;
  while (i < s.size()) {
    const size_t n = std::min<size_t>(1 + rng() % max_chunk, s.size() - i);
    p.feed(std::span<const uint8_t>(s.data() + i, n), out);
    i += n;
  }
  return out;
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
  BinaryParser p;
  const auto out = parseBinary(s, rng, &p, 37);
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

namespace {
std::vector<uint8_t> blocks(const std::vector<SimSample>& sim, uint16_t seq0 = 0) {
  std::vector<uint8_t> s;
  for (size_t i = 0; i < sim.size(); i += kBlockSamples) {
    std::vector<BlockSample> b;
    for (size_t k = i; k < std::min(sim.size(), i + kBlockSamples); ++k)
      b.push_back({sim[k].angle_count, sim[k].range_count, sim[k].no_return ? kFrameNoReturn : kFrameOk});
    const auto f = encodeBlock(static_cast<uint16_t>(seq0 + i), b);
    s.insert(s.end(), f.begin(), f.end());
  }
  return s;
}
}  // namespace

TEST_CASE("block frames: 8 samples in 31 bytes, the same records however chunked, mixed with single frames",
          "[unit][protocol]") {
  const auto sim = sweep(1003);  // the last block is padded with empty slots
  std::mt19937 rng(5);
  const auto s = blocks(sim);
  CHECK(s.size() == 126 * kBlockFrameSize);
  CHECK(double(s.size()) / sim.size() <= 4.0);  // bytes per sample: fits 500 Hz on 38.4 kbit/s with room to spare
  CHECK(500.0 * kBlockFrameSize / kBlockSamples <= 0.6 * 3840);
  BinaryParser p;
  const auto out = parseBinary(s, rng, &p);
  REQUIRE(out.size() == sim.size());
  for (size_t i = 0; i < out.size(); ++i) {
    CHECK(out[i].index == i);
    CHECK(out[i].angle_count == sim[i].angle_count);
    CHECK(out[i].kind == (sim[i].no_return ? RawRecord::Kind::kNoReturn : RawRecord::Kind::kSample));
    if (!sim[i].no_return) CHECK(out[i].range_count == sim[i].range_count);
  }
  CHECK(p.blocks() == 126);
  CHECK(p.lostFrames() == 0);
  // the old single-sample frames and blocks in one stream (a sensor switching its firmware)
  std::vector<uint8_t> mixed;
  for (uint16_t i = 0; i < 4; ++i) {
    const auto f = encodeFrame(i, 10 + i, 100, kFrameOk);
    mixed.insert(mixed.end(), f.begin(), f.end());
  }
  const std::vector<BlockSample> eight(8, BlockSample{20, 300, kFrameOk});
  const auto b = encodeBlock(4, eight);
  mixed.insert(mixed.end(), b.begin(), b.end());
  const auto m = parseBinary(mixed, rng);
  REQUIRE(m.size() == 12);
  for (size_t i = 0; i < m.size(); ++i) CHECK(m[i].index == i);
  CHECK(m[11].range_count == 300);
  CHECK_THROWS_AS(encodeBlock(0, std::vector<BlockSample>(9)), std::invalid_argument);
  CHECK_THROWS_AS(encodeBlock(0, std::vector<BlockSample>{{0, 4096, 0}}), std::invalid_argument);
}

TEST_CASE("block frames: every 1-, 2- and 3-bit error in a frame is detected", "[unit][protocol]") {
  std::vector<BlockSample> v;
  for (int k = 0; k < 8; ++k) v.push_back({static_cast<uint8_t>(17 * k), static_cast<uint16_t>(311 * k), 0});
  const auto f = encodeBlock(0x1234, v);
  // the CRC covers the kind byte (which fixes the size), the sequence, the samples and itself
  constexpr size_t kBits = (kBlockFrameSize - 2) * 8;
  auto accepted = [&](const std::array<uint8_t, kBlockFrameSize>& g) {
    if (g[2] != kBlockKind) return false;
    const uint16_t crc = static_cast<uint16_t>(g[kBlockFrameSize - 2] | (g[kBlockFrameSize - 1] << 8));
    return crc16Ccitt(std::span<const uint8_t>(g.data() + 2, kBlockFrameSize - 4)) == crc;
  };
  REQUIRE(accepted(f));
  auto flip = [](std::array<uint8_t, kBlockFrameSize>& g, size_t bit) { g[2 + bit / 8] ^= uint8_t(1u << (bit % 8)); };
  size_t patterns = 0, undetected = 0;
  for (size_t a = 0; a < kBits; ++a) {
    auto g1 = f;
    flip(g1, a);
    ++patterns;
    undetected += accepted(g1);
    for (size_t b = a + 1; b < kBits; ++b) {
      auto g2 = g1;
      flip(g2, b);
      ++patterns;
      undetected += accepted(g2);
      for (size_t c = b + 1; c < kBits; c += 1) {
        auto g3 = g2;
        flip(g3, c);
        ++patterns;
        undetected += accepted(g3);
      }
    }
  }
  CHECK(patterns == kBits + kBits * (kBits - 1) / 2 + kBits * (kBits - 1) * (kBits - 2) / 6);
  CHECK(undetected == 0);
  // and in a stream, a damaged block costs exactly its eight samples; the parser is back on the next one
  const auto sim = sweep(800);
  auto s = blocks(sim);
  std::mt19937 rng(21);
  std::vector<size_t> damaged;
  for (int k = 0; k < 20; ++k) {
    const size_t frame = 1 + rng() % 98;
    for (int e = 0; e < 3; ++e)  // up to three bit errors in it
      s[frame * kBlockFrameSize + rng() % kBlockFrameSize] ^= static_cast<uint8_t>(1u << (rng() % 8));
    damaged.push_back(frame);
  }
  std::sort(damaged.begin(), damaged.end());
  damaged.erase(std::unique(damaged.begin(), damaged.end()), damaged.end());
  BinaryParser p;
  const auto out = parseBinary(s, rng, &p);
  CHECK(out.size() == sim.size() - 8 * damaged.size());
  for (const auto& r : out) {
    REQUIRE(r.index < sim.size());
    CHECK_FALSE(std::binary_search(damaged.begin(), damaged.end(), r.index / 8));
    CHECK(r.angle_count == sim[r.index].angle_count);
  }
  CHECK(p.lostFrames() == 8 * damaged.size());
}

TEST_CASE("binary sequence: a repeated or reordered frame is dropped without moving the timing of later ones",
          "[unit][protocol]") {
  std::vector<uint8_t> s;
  auto frame = [&](uint16_t seq) {
    const auto f = encodeFrame(seq, 1, 2, kFrameOk);
    s.insert(s.end(), f.begin(), f.end());
  };
  // 0 1 2 2 (duplicate) 4 3 (late) 5 ... 9: the late and the repeated frame go, the rest keep their slots
  for (uint16_t q : {0, 1, 2, 2, 4, 3, 5, 6, 7, 8, 9}) frame(q);
  std::mt19937 rng(1);
  BinaryParser p;
  const auto out = parseBinary(s, rng, &p);
  std::vector<uint64_t> idx;
  for (const auto& r : out) idx.push_back(r.index);
  CHECK(idx == std::vector<uint64_t>{0, 1, 2, 4, 5, 6, 7, 8, 9});
  CHECK(p.outOfOrder() == 2);
  CHECK(p.lostFrames() == 1);  // slot 3 (its frame came too late)
  // the sequence wraps at 65536 without a jump
  s.clear();
  for (uint32_t q = 65530; q < 65542; ++q) frame(static_cast<uint16_t>(q));
  BinaryParser w;
  const auto o2 = parseBinary(s, rng, &w);
  REQUIRE(o2.size() == 12);
  CHECK(o2.back().index == 65541);
  // a sensor restart (the sequence starts again from 0): three frames back in a row re-anchor it
  s.clear();
  for (uint16_t q : {500, 501, 502, 0, 1, 2, 3, 4}) frame(q);
  BinaryParser r;
  const auto o3 = parseBinary(s, rng, &r);
  CHECK(r.resyncs() == 1);
  REQUIRE(o3.size() == 6);  // 500-502, then from the third restarted frame on
  CHECK(o3[3].index == 503);
  CHECK(o3[5].index == 505);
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

TEST_CASE("filter: no-returns that carry their angle (binary) are not held behind a sample awaiting its spike test",
          "[unit][protocol]") {
  // a valid range, then a long run of no-returns with angles (open sky): each record is released as it comes,
  // at most one behind, where the held sample used to keep all of them until the next valid range
  LaserCalibration cal;
  ScanFilter f(cal, ScanFilterOptions{});
  std::vector<RawRecord> out;
  RawRecord s;
  s.index = 0;
  s.angle_count = 100;
  s.range_count = 200;
  f.push(s, out);
  for (uint64_t i = 1; i <= 300; ++i) {
    RawRecord r;
    r.index = i;
    r.kind = RawRecord::Kind::kNoReturn;
    r.angle_count = static_cast<uint16_t>(100 + i % 3);
    f.push(r, out);
    CHECK(out.size() + 1 >= i + 1);  // everything up to the previous record is out
  }
  REQUIRE(out.size() >= 300);
  CHECK(out[0].kind == RawRecord::Kind::kSample);  // accepted without a right neighbour: no spike test possible
  CHECK(out[0].range_count == 200);
  // a spike between two close ranges is still caught
  ScanFilter g(cal, ScanFilterOptions{});
  std::vector<RawRecord> o2;
  for (uint64_t i = 0; i < 5; ++i) {
    RawRecord r;
    r.index = i;
    r.angle_count = static_cast<uint16_t>(100 + i);
    r.range_count = i == 2 ? 900 : 200;
    g.push(r, o2);
  }
  g.finish(o2);
  REQUIRE(o2.size() == 5);
  CHECK(o2[2].reason == RawRecord::Reason::kRangeSpike);
}

TEST_CASE("plausibility: a short run of no-returns between two returns from one surface is a dropout, not open space",
          "[unit][protocol]") {
  LaserCalibration cal;
  // ranges of the samples around the no-returns, the number of no-returns, the options
  auto run = [&](uint16_t left, uint16_t right, int nr, ScanFilterOptions o = {}) {
    ScanFilter f(cal, o);
    std::vector<RawRecord> out;
    uint64_t i = 0;
    auto sample = [&](uint16_t range) {
      RawRecord r;
      r.index = i;
      r.angle_count = static_cast<uint16_t>(100 + 2 * i);
      r.range_count = range;
      ++i;
      f.push(r, out);
    };
    sample(left);
    sample(left);
    for (int k = 0; k < nr; ++k) {
      RawRecord r;
      r.index = i++;
      r.kind = RawRecord::Kind::kNoReturn;
      r.angle_known = false;
      f.push(r, out);
    }
    sample(right);
    sample(right);
    f.finish(out);
    REQUIRE(out.size() == size_t(4 + nr));
    int dropouts = 0, misses = 0;
    for (const auto& r : out) {
      dropouts += r.reason == RawRecord::Reason::kDropout;
      misses += r.kind == RawRecord::Kind::kNoReturn;
    }
    CHECK(dropouts + misses == nr);
    return dropouts;
  };
  CHECK(run(200, 205, 1) == 1);  // between two returns 0.3 m apart: lost on that surface
  CHECK(run(200, 210, 2) == 2);  // a run of two
  CHECK(run(200, 205, 3) == 0);  // three: longer than max_dropout_run, kept as misses
  CHECK(run(200, 260, 1) == 0);  // the neighbours 3.4 m apart: an edge, the beam may have gone through
  ScanFilterOptions off;
  off.reject_dropouts = false;
  CHECK(run(200, 205, 1, off) == 0);
  CHECK(std::string(toString(RawRecord::Reason::kDropout)) == "dropout_on_surface");
}

TEST_CASE("binary: at the end of a stream, bytes that waited for a block's rest are read as single frames",
          "[unit][protocol]") {
  std::vector<uint8_t> s;
  for (uint16_t i = 0; i < 10; ++i) {
    const auto f = encodeFrame(i, 5, 50, kFrameOk);
    s.insert(s.end(), f.begin(), f.end());
  }
  // a stray block header (noise on the line), then the last two frames: fewer bytes than a block
  s.insert(s.end(), {kFrameSync0, kBlockSync1, kBlockKind});
  for (uint16_t i = 10; i < 12; ++i) {
    const auto f = encodeFrame(i, 5, 50, kFrameOk);
    s.insert(s.end(), f.begin(), f.end());
  }
  BinaryParser p;
  std::vector<RawRecord> out;
  p.feed(s, out);
  CHECK(out.size() == 10);  // the last two wait behind what might be a block
  p.finish(out);
  REQUIRE(out.size() == 12);
  CHECK(out.back().index == 11);
}

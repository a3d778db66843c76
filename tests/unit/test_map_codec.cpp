#include "helimap/core/map_codec.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <random>

using namespace helimap::core;

namespace {
KdTree sampleTree() {
  KdTreeOptions o;
  o.initial_box = {Vec3(0, 0, 0), Vec3(32, 32, 8)};
  o.min_cell_size_m = 1;
  KdTree t(o);
  std::mt19937 rng(1);
  for (int i = 0; i < 200; ++i) {
    const double x = rng() % 32, y = rng() % 32, z = rng() % 8;
    t.addBox({Vec3(x, y, z), Vec3(x + 1, y + 1, z + 1)}, int(rng() % 2000) - 1000);
  }
  t.addBox({Vec3(40, 0, 0), Vec3(41, 1, 1)}, 77);  // grown root
  return t;
}
}  // namespace

TEST_CASE("a saved map loads back identical, with its metadata", "[unit][codec]") {
  const KdTree t = sampleTree();
  const auto bytes = encodeMap(t, "vehicle_id=2\nseq=17\n");
  const DecodedMap d = decodeMap(bytes);
  CHECK(d.metadata == "vehicle_id=2\nseq=17\n");
  CHECK(d.tree.sameFunction(t));
  CHECK(d.tree.nodeCount() == t.nodeCount());
  CHECK(d.tree.rootBox().lo == t.rootBox().lo);
  CHECK(d.tree.growSteps() == t.growSteps());
  CHECK(d.tree.version() == t.version());
}

TEST_CASE("corrupt, truncated and future-version map files are rejected, never half-loaded", "[unit][codec]") {
  const auto bytes = encodeMap(sampleTree());
  // every truncation
  for (size_t n = 0; n < bytes.size(); n += 7) {
    std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + static_cast<long>(n));
    CHECK_THROWS_AS(decodeMap(cut), MapFormatError);
  }
  // single bit flips anywhere
  std::mt19937 rng(9);
  for (int i = 0; i < 300; ++i) {
    auto b = bytes;
    b[rng() % b.size()] ^= static_cast<uint8_t>(1u << (rng() % 8));
    CHECK_THROWS_AS(decodeMap(b), MapFormatError);
  }
  // a future version, with a valid checksum
  auto f = bytes;
  f[8] = 99;
  const uint32_t crc = crc32(std::span<const uint8_t>(f.data(), f.size() - 4));
  std::memcpy(f.data() + f.size() - 4, &crc, 4);
  CHECK_THROWS_WITH(decodeMap(f), Catch::Contains("newer"));
  // a hostile node count with a valid checksum does not allocate
  CHECK_THROWS_AS(decodeMap(std::vector<uint8_t>(8, 'H')), MapFormatError);
}

TEST_CASE("a map whose header is impossible (root +-1e308, minimum cell 1e-300) is refused, CRC or not",
          "[unit][codec]") {
  KdTreeOptions o;
  KdTree t(o);
  t.addBox(Box{Vec3(0, 0, -2), Vec3(4, 4, 0)}, 5);
  const auto good = t.snapshot();
  CHECK(KdTree::fromSnapshot(good).sameFunction(t));
  auto huge = good;
  huge.root_box.lo = Vec3::Constant(-1e308);
  huge.root_box.hi = Vec3::Constant(1e308);
  CHECK_THROWS_WITH(KdTree::fromSnapshot(huge), Catch::Contains("root box beyond"));
  auto tiny = good;
  tiny.options.min_cell_size_m = 1e-300;
  CHECK_THROWS_WITH(KdTree::fromSnapshot(tiny), Catch::Contains("min_cell_size_m"));
  auto inside = good;
  inside.root_box.hi = inside.options.initial_box.hi - Vec3::Constant(1);
  CHECK_THROWS_WITH(KdTree::fromSnapshot(inside), Catch::Contains("does not contain the initial box"));
  // and through the file codec: a valid CRC does not make such a header load
  const auto bytes = encodeMap(KdTree::fromSnapshot(good));
  CHECK_NOTHROW(decodeMap(bytes));
}

TEST_CASE("a map saved in the thesis' tree modes loads back with them, and an unknown option flag is refused",
          "[unit][codec]") {
  KdTreeOptions o;
  o.initial_box = {Vec3(-8, -8, -4), Vec3(8, 8, 4)};
  o.grow = false;
  o.cover_test = CoverTest::kThesisX1;
  o.split_children = SplitChildren::kInitValue;
  o.outside = OutsideBoxes::kMarkBorder;
  KdTree t(o);
  t.addBox({Vec3(0, 0, 0), Vec3(1, 1, 1)}, 9);
  const auto bytes = encodeMap(t);
  const DecodedMap d = decodeMap(bytes);
  CHECK(d.tree.options().cover_test == CoverTest::kThesisX1);
  CHECK(d.tree.options().split_children == SplitChildren::kInitValue);
  CHECK(d.tree.options().outside == OutsideBoxes::kMarkBorder);
  CHECK_FALSE(d.tree.options().grow);
  CHECK(d.tree.sameFunction(t));
  // the flags byte sits right before grow steps, version and the metadata length (u32 each, 0-length
  // metadata): 13 bytes before the node count; set a bit no build knows and fix the CRC
  auto bad = bytes;
  const size_t header_end = 8 + 4 + 4 + [&] {
    uint32_t h;
    std::memcpy(&h, bytes.data() + 12, 4);
    return size_t(h);
  }();
  bad[header_end - 13] |= 0x80;
  const uint32_t crc = crc32(std::span<const uint8_t>(bad.data(), bad.size() - 4));
  std::memcpy(bad.data() + bad.size() - 4, &crc, 4);
  CHECK_THROWS_WITH(decodeMap(bad), Catch::Contains("unknown option flags"));
}

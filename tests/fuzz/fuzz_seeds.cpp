// Writes the seed corpora the binary targets start from (scripts/fuzz.sh runs
// it): real encodings of small maps, journals, packed leaves, sweeps in both
// laser protocols, a nav log and a .bt. The YAML targets start from the
// repository's own config, world, flight and mission files.
#include "helimap/core/journal.hpp"
#include "helimap/core/local_map.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/nav_log.hpp"
#include "helimap/core/protocol.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/link/leaf_pack.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

using namespace helimap;
using core::Box;
using core::Vec3;

namespace {
std::string g_dir;
void put(const std::string& target, const std::string& name, const std::vector<uint8_t>& b) {
  std::filesystem::create_directories(g_dir + "/" + target);
  FILE* f = std::fopen((g_dir + "/" + target + "/" + name).c_str(), "wb");
  if (!f) return;
  std::fwrite(b.data(), 1, b.size(), f);
  std::fclose(f);
}
std::vector<uint8_t> bytes(const std::string& s) {
  return {s.begin(), s.end()};
}
std::vector<core::DeltaLeaf> leaves() {
  std::vector<core::DeltaLeaf> v;
  for (int i = 0; i < 6; ++i) v.push_back({Box{Vec3(i, 0, -2), Vec3(i + 1, 1, -1)}, (i % 2 ? 1 : -1) * 400 * (i + 1)});
  return v;
}
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds DIR\n");
    return 2;
  }
  g_dir = argv[1];
  // maps
  core::KdTreeOptions o;
  o.initial_box = {Vec3(-16, -16, -8), Vec3(16, 16, 8)};
  o.min_cell_size_m = 0.5;
  core::KdTree t(o);
  for (const auto& l : leaves()) t.addBox(l.box, l.value);
  t.conglomerate();
  put("map_codec", "small.hmap", core::encodeMap(t, "vehicle_id=1\nincarnation=2\n"));
  core::SharedMap sm(o, o);
  (void)sm.apply(1, 0, 5, leaves());
  put("map_codec", "shared.hmap", core::encodeShared(sm, 7));
  core::LocalMapOptions lo;
  lo.dims = {8, 8, 4};
  core::LocalMap lm(lo);
  put("map_codec", "frame.hwin", core::encodeWindowFrame(core::captureWindow(lm, 1, 1000)));
  // journal
  auto j = core::encodeJournalHeader(3);
  for (int k = 0; k < 3; ++k) {
    const auto lv = leaves();
    const auto rec = core::encodeJournalRecord(
        core::encodeJournalEntry(core::JournalEntry::Kind::kDelta, 1, k, 1, k, k + 1, std::span(lv).first(2 + k)));
    j.insert(j.end(), rec.begin(), rec.end());
  }
  put("journal", "three.journal", j);
  // packed leaves: the count first
  {
    const auto lv = leaves();
    auto p = link::packLeaves(lv);
    std::vector<uint8_t> b(4);
    const uint32_t n = static_cast<uint32_t>(lv.size());
    std::memcpy(b.data(), &n, 4);
    b.insert(b.end(), p.begin(), p.end());
    put("packed_leaves", "six", b);
  }
  // a sweep in PIC ASCII (with '!' no-returns) and in binary frames, single and block
  std::string ascii(1, char(7));
  std::vector<uint8_t> single{13}, block{31};
  core::BlockWriter bw;
  std::string blocks;
  for (int i = 0; i < 200; ++i) {
    const auto a = static_cast<uint8_t>(128 + 100 * std::sin(i * 0.05));
    const bool none = i % 9 == 0;
    const auto r = static_cast<uint16_t>(200 + (i * 37) % 300);
    ascii += core::encodeAscii(none, a, r);
    const auto f = core::encodeFrame(static_cast<uint16_t>(i), a, r, none ? 1 : 0);
    single.insert(single.end(), f.begin(), f.end());
    bw.push(static_cast<uint64_t>(i), core::BlockSample{a, r, static_cast<uint8_t>(none ? 1 : 0)}, blocks);
  }
  bw.flush(blocks);
  block.insert(block.end(), blocks.begin(), blocks.end());
  put("ascii", "sweep.txt", bytes(ascii));
  put("binary", "single.bin", single);
  put("binary", "block.bin", block);
  // a nav log with the optional columns
  std::string nav = std::string(core::kNavLogQualityHeader) + "\n";
  for (int i = 0; i < 20; ++i)
    nav += std::to_string(i * 0.01) + ",60," + std::to_string(-60 + i * 0.1) + ",-9,0.001,-0.002,1.57,0.05," +
           std::to_string(i % 3) + "\n";
  put("nav_log", "quality.csv", bytes(nav));
  put("nav_log", "plain.csv", bytes(std::string(core::kNavLogHeader) + "\n0,1,2,-3,0,0,0\n0.01,1,2,-3,0,0,0.1\n"));
  // a .bt: the root with two inner children, each with free and occupied leaves
  std::string bt = "# Octomap OcTree binary file\nid OcTree\nsize 9\nres 0.1\ndata\n";
  bt += std::string("\x03\x00\x00\xc0", 4);  // child 0 inner, child 7 inner
  for (int k = 0; k < 2; ++k) bt += std::string("\x96\x69", 2);
  put("bt", "small.bt", bytes(bt));
  return 0;
}

// helimap-mapctl on saved maps with known content; the .bt interchange
// checked with Debian's liboctomap; hostile .bt files.
#include "helimap/core/map_codec.hpp"
#include "helimap/interchange/interchange.hpp"
#include "helimap/io/files.hpp"

#include <octomap/OcTree.h>

#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <sys/wait.h>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

using namespace helimap;
using namespace helimap::core;

namespace {
const std::string kDir = "/tmp/helimap_mapctl_" + std::to_string(::getpid());

KdTree sampleMap() {
  KdTreeOptions o;
  o.initial_box = {Vec3(-32, -32, -16), Vec3(32, 32, 16)};
  o.min_cell_size_m = 0.5;
  KdTree t(o);
  t.addBox({Vec3(-20, -20, -8), Vec3(20, 20, 0)}, -1992);
  t.addBox({Vec3(5, -10, -6), Vec3(6, 10, 0)}, 3476);  // a wall east-west at x in [5, 6)
  t.conglomerate();
  return t;
}

std::string saveMap(const KdTree& t, const std::string& name) {
  std::filesystem::create_directories(kDir);
  const std::string p = kDir + "/" + name;
  io::atomicWriteFile(p, encodeMap(t));
  return p;
}

struct Run {
  int code;
  std::string out;
};
Run mapctl(const std::string& args) {
  const std::string cmd = std::string(HELIMAP_BIN_DIR) + "/helimap-mapctl " + args + " 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, f)) out.append(buf, n);
  const int st = pclose(f);
  return {WEXITSTATUS(st), out};
}
}  // namespace

TEST_CASE("mapctl info, at, ray, clearance answer from the saved map, as text and JSON", "[unit][mapctl]") {
  const std::string m = saveMap(sampleMap(), "a.hmap");
  auto r = mapctl("info " + m + " --json");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("\"occupied_leaves\":") && Catch::Contains("\"min_cell_m\":0.5"));
  r = mapctl("at " + m + " 5.5 0 -3");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("occupied") && Catch::Contains("3476"));
  r = mapctl("at " + m + " 0 0 -3 --json");
  CHECK_THAT(r.out, Catch::Contains("\"class\":\"free\""));
  r = mapctl("ray " + m + " 0 0 -3 1 0 0 --json");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("\"hit\":true") && Catch::Contains("\"distance_m\":5.0"));
  r = mapctl("ray " + m + " 0 0 -3 -1 0 0 --max-range 10");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("no obstacle within 10"));
  r = mapctl("clearance " + m + " 2 0 -3 --json");
  CHECK_THAT(r.out, Catch::Contains("\"clearance_m\":3.0"));
  // bad arguments and bad files
  CHECK(mapctl("at " + m + " 1 two 3").code == 2);
  CHECK_THAT(mapctl("at " + m + " 1 two 3").out, Catch::Contains("expects a number"));
  CHECK(mapctl("frobnicate " + m).code == 2);
  std::ofstream(kDir + "/junk.hmap") << "this is not a helimap map file, only text";
  r = mapctl("info " + kDir + "/junk.hmap");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("junk.hmap") && Catch::Contains("magic"));
  CHECK(mapctl("info /nonexistent.hmap").code == 1);
  CHECK(mapctl("--help").code == 0);
}

TEST_CASE("mapctl export csv, ply, bt, and the .bt loads in liboctomap with matching occupancy", "[unit][mapctl][bt]") {
  const KdTree t = sampleMap();
  const std::string m = saveMap(t, "b.hmap");
  REQUIRE(mapctl("export " + m + " --csv " + kDir + "/b.csv").code == 0);
  std::ifstream csv(kDir + "/b.csv");
  std::string header;
  std::getline(csv, header);
  CHECK(header == "x0,y0,z0,x1,y1,z1,occupancy");
  size_t rows = 0;
  for (std::string l; std::getline(csv, l);) ++rows;
  CHECK(rows >= 1);
  REQUIRE(mapctl("export " + m + " --ply " + kDir + "/b.ply").code == 0);
  std::ifstream ply(kDir + "/b.ply");
  std::getline(ply, header);
  CHECK(header == "ply");
  REQUIRE(mapctl("export " + m + " --bt " + kDir + "/b.bt").code == 0);
  octomap::OcTree ot(0.1);
  REQUIRE(ot.readBinary(kDir + "/b.bt"));
  CHECK(ot.getResolution() == Approx(0.5));
  size_t checked = 0, agree = 0;
  std::mt19937 rng(2);
  for (int i = 0; i < 4000; ++i) {
    const Vec3 p(-19.9 + (rng() % 3980) / 100.0, -19.9 + (rng() % 3980) / 100.0, -7.9 + (rng() % 790) / 100.0);
    const auto l = t.leafAt(p);
    REQUIRE(l);
    const octomap::OcTreeNode* n = ot.search(p.x(), p.y(), p.z());
    REQUIRE(n);
    ++checked;
    agree += (l->value > 0) == ot.isNodeOccupied(n);
  }
  CHECK(agree == checked);
  // and back: our validating reader, then the import
  const auto bt = interchange::readBt(kDir + "/b.bt");
  CHECK(bt.resolution == Approx(0.5));
  KdTreeOptions o;
  o.initial_box = {Vec3(-32, -32, -16), Vec3(32, 32, 16)};
  o.min_cell_size_m = 0.5;
  KdTree back(o);
  interchange::importBt(bt, back);
  for (const Vec3& p : {Vec3(5.5, 0, -3), Vec3(0, 0, -3), Vec3(5.5, 9.7, -0.2)})
    CHECK((back.leafAt(p)->value > 0) == (t.leafAt(p)->value > 0));
  REQUIRE(mapctl("import-bt " + kDir + "/b.bt " + kDir + "/prior.hmap").code == 0);
  CHECK_THAT(mapctl("at " + kDir + "/prior.hmap 5.5 0 -3").out, Catch::Contains("occupied"));
}

TEST_CASE("a corrupt or hostile .bt is rejected and never crashes the reader", "[unit][bt]") {
  const std::string m = saveMap(sampleMap(), "c.hmap");
  REQUIRE(mapctl("export " + m + " --bt " + kDir + "/c.bt").code == 0);
  const auto good = *io::readFile(kDir + "/c.bt");
  std::mt19937 rng(5);
  size_t rejected = 0;
  for (int i = 0; i < 400; ++i) {
    auto b = good;
    if (i % 2) {
      b.resize(rng() % b.size());  // truncated
    } else {
      for (int k = 0; k < 3; ++k) b[rng() % b.size()] = static_cast<uint8_t>(rng());
    }
    io::atomicWriteFile(kDir + "/bad.bt", b);
    try {
      const auto bt = interchange::readBt(kDir + "/bad.bt");
      CHECK(bt.leaves.size() <= good.size() * 4);  // bounded by the file size
    } catch (const interchange::BtFormatError&) {
      ++rejected;
    }
  }
  CHECK(rejected > 150);
  // a header that lies about its size, and a tree deeper than OctoMap allows
  std::string deep = "# Octomap OcTree binary file\nid OcTree\nsize 99999999999\nres 0.1\ndata\n";
  for (int d = 0; d < 20; ++d) deep += std::string("\x03\x00", 2);  // child 0 inner, again and again
  io::atomicWriteFile(kDir + "/deep.bt", deep);
  CHECK_THROWS_WITH(interchange::readBt(kDir + "/deep.bt"), Catch::Contains("deeper than 16"));
  io::atomicWriteFile(kDir + "/res.bt", std::string("# Octomap OcTree binary file\nid OcTree\nres -1\ndata\n"));
  CHECK_THROWS_WITH(interchange::readBt(kDir + "/res.bt"), Catch::Contains("resolution"));
  CHECK(mapctl("import-bt " + kDir + "/deep.bt " + kDir + "/x.hmap").code == 1);
  // a few bytes that are eight free leaves of 3.3 km: cut along the tree's split planes down to
  // 0.1 m cells they would be ~10^10 leaves (it took 0.95 GB from a 9.5 kB file before the bound)
  io::atomicWriteFile(kDir + "/wide.bt",
                      std::string("# Octomap OcTree binary file\nid OcTree\nres 0.1\ndata\n") + "\x55\x55");
  REQUIRE(interchange::readBt(kDir + "/wide.bt").leaves.size() == 8);
  const auto r = mapctl("import-bt " + kDir + "/wide.bt " + kDir + "/w.hmap");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("could make up to") && Catch::Contains("more than"));
}

TEST_CASE("mapctl render, diff and plan write pictures and give known answers", "[unit][mapctl]") {
  const KdTree a = sampleMap();
  KdTree b = sampleMap();
  b.addBox({Vec3(-10, -10, -6), Vec3(-9, -5, 0)}, 3476);  // a new obstacle in b
  const std::string ma = saveMap(a, "d.hmap"), mb = saveMap(b, "e.hmap");
  REQUIRE(mapctl("render " + ma + " " + kDir + "/d.png --title TEST").code == 0);
  std::ifstream png(kDir + "/d.png", std::ios::binary);
  char sig[8];
  png.read(sig, 8);
  CHECK(std::string(sig + 1, 3) == "PNG");
  auto r = mapctl("diff " + ma + " " + mb + " --png " + kDir + "/diff.png --json");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("\"occupied_only_in_b\":") && !Catch::Contains("\"occupied_only_in_b\":0,"));
  CHECK_THAT(r.out, Catch::Contains("\"occupied_only_in_a\":0"));
  // plan around the wall (it spans y in [-10, 10]): the path goes past its end
  r = mapctl("plan " + ma + " 0 0 -3 12 0 -3 --clearance 1 --json --png " + kDir + "/plan.png");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("\"found\":true"));
  // unknown space blocked: a goal outside the known volume has no path
  r = mapctl("plan " + ma + " 0 0 -3 0 0 -12");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("no path"));
  CHECK(mapctl("plan " + ma + " 0 0 -3 0 0 -12 --unknown free").code == 0);
  CHECK(mapctl("plan " + ma + " 0 0 -3 0 0 -12 --unknown maybe").code == 2);
}

namespace {
uint32_t pngDim(const std::string& path, int offset) {
  std::ifstream f(path, std::ios::binary);
  std::vector<unsigned char> b(24);
  f.read(reinterpret_cast<char*>(b.data()), 24);
  return (uint32_t(b[offset]) << 24) | (uint32_t(b[offset + 1]) << 16) | (uint32_t(b[offset + 2]) << 8) | b[offset + 3];
}
}  // namespace

TEST_CASE("helimap-replay --trace-csv and mapctl chart: memory and CPU against distance flown, as a picture",
          "[unit][mapctl]") {
  std::filesystem::create_directories(kDir);
  const std::string bin = HELIMAP_BIN_DIR, src = HELIMAP_SOURCE_DIR;
  const std::string nav = kDir + "/nav.csv", laser = kDir + "/laser.txt", trace = kDir + "/trace.csv";
  REQUIRE(std::system((bin + "/helimap-sim-capture --flight " + src + "/tests/data/flight1.yaml --world " + src +
                       "/config/worlds/urban.yaml --calib " + src + "/config/laser_calib.yaml --nav-out " + nav +
                       " --laser-out " + laser + " > /dev/null")
                          .c_str()) == 0);
  REQUIRE(std::system((bin + "/helimap-replay --nav " + nav + " --laser " + laser + " --calib " + src +
                       "/config/laser_calib.yaml --export-csv " + kDir + "/m.csv --trace-csv " + trace + " > /dev/null")
                          .c_str()) == 0);
  std::ifstream in(trace);
  std::string line;
  std::getline(in, line);
  CHECK(line == "t_s,north_m,east_m,distance_m,tree_bytes,leaves,cpu_s,max_batch_ms");
  double last_t = -1, last_d = -1, last_cpu = -1;
  size_t rows = 0, last_bytes = 0;
  while (std::getline(in, line)) {
    double t, n, e, d, cpu, ms;
    size_t bytes, leaves;
    REQUIRE(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%zu,%zu,%lf,%lf", &t, &n, &e, &d, &bytes, &leaves, &cpu, &ms) ==
            8);
    CHECK(t > last_t);   // one row per mission second
    CHECK(d >= last_d);  // distance only grows
    CHECK(cpu >= last_cpu);
    CHECK(ms >= 0);
    last_t = t, last_d = d, last_cpu = cpu, last_bytes = bytes;
    ++rows;
  }
  CHECK(rows >= 20);   // the test flight is ~25 s
  CHECK(last_d > 60);  // ~90 m flown (takeoff, 40 m in, a quarter orbit of 26 m radius)
  CHECK(last_bytes > 10000);
  const std::string png = kDir + "/trace.png";
  auto r = mapctl("chart " + trace + " " + png +
                  " --x distance_m --y tree_bytes,cpu_s --scale 1e-6,1 --labels 'map, MB;cpu, s' --title T");
  CHECK(r.code == 0);
  CHECK(pngDim(png, 16) == 900);                            // width
  CHECK(pngDim(png, 20) == 64 + 2 * (220 + 54) - 54 + 52);  // two panels (top margin, panels and gap, x axis)
  // a bad row is refused with its line number; an unknown column by name
  std::ofstream(kDir + "/bad.csv") << "a,b\n1,2\n3,x\n";
  r = mapctl("chart " + kDir + "/bad.csv " + png + " --x a --y b");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("bad.csv:3: not a row of numbers"));
  r = mapctl("chart " + kDir + "/bad.csv " + png + " --x a --y c");
  CHECK(r.code == 1);
  CHECK_THAT(r.out, Catch::Contains("no column 'c'"));
}

TEST_CASE("mapctl report draws what it can read and refuses hostile plot data without stopping",
          "[unit][mapctl][report]") {
  namespace fs = std::filesystem;
  const std::string out = kDir + "/report";
  fs::remove_all(out);
  fs::create_directories(out + "/state/history");
  const KdTree t = sampleMap();
  io::atomicWriteFile(out + "/state/shared.hmap", encodeMap(t));
  // two missions' history copies in one directory: the report animates the later one (its mission clock
  // restarts), in the order they were written, then the final map
  const auto base = fs::file_time_type::clock::now() - std::chrono::hours(1);
  int k = 0;
  for (const char* name : {"shared_000000006000.hmap", "shared_000000012000.hmap", "shared_000000018000.hmap",
                           "shared_000000005000.hmap", "shared_000000011000.hmap"}) {
    io::atomicWriteFile(out + "/state/history/" + name, encodeMap(t));
    fs::last_write_time(out + "/state/history/" + name, base + std::chrono::seconds(10 * k++));
  }
  std::ofstream(out + "/state/history/shared_000000008000.hmap") << "not a map";  // skipped, named
  fs::last_write_time(out + "/state/history/shared_000000008000.hmap", base + std::chrono::seconds(35));
  // hostile histogram rows: a bin edge of 2^63+ (a loop doubling to it would never end), edges that are
  // no bin's, a vehicle past 32 bits, an unknown stage, non-numbers; one good row per stage
  std::ofstream(out + "/latency_hist.csv") << "vehicle,stage,le_us,count\n"
                                           << "1,stamp_to_local,10000000000000000000,5\n"
                                           << "1,stamp_to_local,3,5\n1,stamp_to_local,1e300,5\n"
                                           << "99999999999,stamp_to_local,1024,5\n1,elsewhere,1024,5\n"
                                           << "x,stamp_to_local,1024,y\n1,stamp_to_local\n"
                                           << "1,stamp_to_local,2048,40\n2,stamp_to_shared,131072,7\n";
  std::ofstream(out + "/metrics.csv") << "t_s,name,metric,value\n0,launch,wall_s,0\nnan,a,cpu_s,1\n"
                                      << "1,launch,wall_s,1\n1,a.1,cpu_s,0.5\n2,launch,wall_s,2\n2,a.1,cpu_s,1.0\n"
                                      << "2,map:shared,memory_bytes,1e400\n3,launch,wall_s,3\n3,a.1,cpu_s,1.25\n"
                                      << "1,map:shared,memory_bytes,50000\n3,map:shared,memory_bytes,60000\n";
  std::ofstream(out + "/state/lock_log.csv") << "t_ns,event,vehicle,token,expiry_ns,detail\n"
                                             << "0,start,0,1,0,\n1000000000,grant,1,1,0,\n2000000000,release,1,1,0,\n"
                                             << "0,start,0,1,0,\n500000000,grant,2,2,0,\n900000000,release,2,2,0,\n"
                                             << "950000000,grant,-4,3,0,\n1200000000,grant,3,4,0,\n";
  const auto r = mapctl("report " + out + " --json");
  INFO(r.out);
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains("shared_000000008000.hmap skipped"));
  CHECK_THAT(r.out, Catch::Contains("\"shared_growth_frames\": 3"));  // 5 s and 11 s of the later run, the end
  for (const char* p : {"latency_local.png", "latency_shared.png", "cpu.png", "memory.png", "locks.png",
                        "locks_zoom.png", "shared_growth.gif", "shared.png"}) {
    INFO(p);
    CHECK(fs::file_size(out + "/" + p) > 1000);
  }
  // the lock log since its last start: vehicles 2 and 3 (3 still held at the end), not 1
  CHECK_THAT(r.out, Catch::Contains("\"locks.png\""));
  // a FIFO in place of a CSV is refused, not read forever
  fs::remove(out + "/metrics.csv");
  REQUIRE(::mkfifo((out + "/metrics.csv").c_str(), 0600) == 0);
  const auto r2 = mapctl("report " + out);
  CHECK(r2.code == 0);
  CHECK_THAT(r2.out, Catch::Contains("metrics.csv: not a regular file"));
  fs::remove_all(out);
}

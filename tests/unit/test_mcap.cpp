// MCAP recordings (libs/mcap): what the writer writes, the reader reads back;
// a cut-short file is read up to its last whole record; damage is refused,
// naming what was wrong. (@mcap/core, a reader nobody here wrote, reads the
// recorder's files in the integration suite: test_topic.cpp.)
#include "helimap/mcap/mcap.hpp"

#include <catch2/catch.hpp>

#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

using namespace helimap;
namespace fs = std::filesystem;

namespace {
std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
std::string tmpPath(const std::string& name) {
  return (fs::temp_directory_path() / ("helimap_mcap_" + std::to_string(::getpid()) + "_" + name)).string();
}
// n messages on two channels, 1 ms apart, chunks of about 4 kB
std::string writeFile(const std::string& path, int n) {
  mcap::WriterOptions o;
  o.chunk_bytes = 4096;
  mcap::Writer w(path, o);
  const uint16_t s = w.addSchema("helimap::msg::NavState", "omgidl", "module helimap { };");
  const uint16_t a = w.addChannel(s, "helimap/nav", "cdr", {{"dds_type", "helimap::msg::NavState"}});
  const uint16_t b = w.addChannel(s, "helimap/clock", "cdr");
  for (int i = 0; i < n; ++i) {
    const std::string payload = "sample " + std::to_string(i) + std::string(static_cast<size_t>(i % 50), 'x');
    w.write(i % 3 ? a : b, 1'000'000'000ull + static_cast<uint64_t>(i) * 1'000'000, 5 + static_cast<uint64_t>(i),
            payload.data(), payload.size());
  }
  w.close();
  return slurp(path);
}
}  // namespace

TEST_CASE("an MCAP file reads back: schemas, channels, messages in order with their stamps, chunked and indexed",
          "[unit][mcap]") {
  const std::string path = tmpPath("round.mcap");
  const std::string bytes = writeFile(path, 2000);
  const mcap::File f = mcap::read(path, false);
  CHECK(f.summary);
  CHECK(f.library == "helimap");
  REQUIRE(f.schemas.size() == 1);
  CHECK(f.schemas.at(1).encoding == "omgidl");
  REQUIRE(f.channels.size() == 2);
  CHECK(f.channels.at(0).topic == "helimap/nav");
  CHECK(f.channels.at(0).metadata.at("dds_type") == "helimap::msg::NavState");
  CHECK(f.channels.at(1).metadata.empty());
  CHECK(f.chunks > 10);  // 4 kB chunks
  REQUIRE(f.messages.size() == 2000);
  uint32_t seq[2] = {0, 0};
  for (int i = 0; i < 2000; ++i) {
    const auto& m = f.messages[static_cast<size_t>(i)];
    CHECK(m.channel_id == (i % 3 ? 0 : 1));
    CHECK(m.sequence == seq[m.channel_id]++);
    CHECK(m.log_time == 1'000'000'000ull + static_cast<uint64_t>(i) * 1'000'000);
    CHECK(m.publish_time == 5 + static_cast<uint64_t>(i));
    CHECK(m.data == "sample " + std::to_string(i) + std::string(static_cast<size_t>(i % 50), 'x'));
  }
  // compressed: smaller than the message records alone (31 bytes of header each)
  size_t raw = 0;
  for (const auto& m : f.messages) raw += 31 + m.data.size();
  CHECK(bytes.size() < raw);
  CHECK(mcap::crc32("123456789", 9) == 0xCBF43926u);  // the CRC-32 check value
  fs::remove(path);
}

TEST_CASE("a recording cut short is read up to its last whole chunk, and damage is refused naming it", "[unit][mcap]") {
  const std::string path = tmpPath("cut.mcap");
  const std::string bytes = writeFile(path, 2000);
  const size_t whole = mcap::parse(bytes).messages.size();
  // cut anywhere: never a crash, never a message that was not written, fewer messages the earlier the cut
  size_t last = 0;
  for (size_t cut = 8; cut < bytes.size(); cut += 997) {
    const mcap::File f = mcap::parse(bytes.substr(0, cut));
    CHECK_FALSE(f.summary);
    CHECK(f.messages.size() <= whole);
    CHECK(f.messages.size() >= last);
    last = f.messages.size();
  }
  CHECK(last > whole / 2);
  CHECK_THROWS_WITH(mcap::parse(bytes.substr(0, bytes.size() / 2), false), Catch::Contains("no footer"));
  CHECK_THROWS_WITH(mcap::parse("not an mcap file at all"), Catch::Contains("not an MCAP file"));
  // a flipped bit anywhere: the file is refused naming where (a chunk's CRC or zstd, the data
  // section's CRC, the summary's), or, where the flip hit the footer or the closing magic, read
  // with every message intact; never a changed message
  const mcap::File ok = mcap::parse(bytes);
  int refused = 0;
  std::mt19937 rng(3);
  for (int k = 0; k < 300; ++k) {
    std::string bad = bytes;
    const size_t at = 8 + rng() % (bytes.size() - 8);
    bad[at] = static_cast<char>(bad[at] ^ (1 << (rng() % 8)));
    try {
      const mcap::File f = mcap::parse(bad);
      INFO("flip at " << at << " of " << bytes.size());
      REQUIRE(f.messages.size() == ok.messages.size());
      for (size_t i = 0; i < f.messages.size(); ++i) CHECK(f.messages[i].data == ok.messages[i].data);
    } catch (const mcap::Error& e) {
      ++refused;
      INFO(e.what());
      CHECK(std::string(e.what()).find("at byte") != std::string::npos);
    }
  }
  CHECK(refused > 280);
  fs::remove(path);
}

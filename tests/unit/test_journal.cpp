// The write-ahead journal: its format (torn tails, bad CRCs, generations),
// its file, and crash recovery of the merger's and a global mapper's state
// at every moment of a run (a crash leaves any prefix of what was written
// since the last sync; what was synced must all come back, once).
#include "helimap/core/journal.hpp"
#include "helimap/core/map_codec.hpp"
#include "helimap/core/pipeline.hpp"
#include "helimap/core/shared_map_codec.hpp"
#include "helimap/io/background_writer.hpp"
#include "helimap/io/files.hpp"
#include "helimap/io/journal_file.hpp"

#include <sys/stat.h>
#include <unistd.h>
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <mutex>
#include <random>
#include <thread>

using namespace helimap;
using core::Box;
using core::DeltaLeaf;
using core::Vec3;

namespace {
std::string tmpDir(const std::string& name) {
  const auto d =
      std::filesystem::temp_directory_path() / ("helimap_journal_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d.string();
}
std::vector<uint8_t> payload(size_t n, uint8_t seed) {
  std::vector<uint8_t> p(n);
  for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint8_t>(seed + i * 7);
  return p;
}
std::vector<DeltaLeaf> randomLeaves(std::mt19937& rng, size_t n) {
  std::uniform_int_distribution<int> cell(-40, 39), size(1, 4), val(-2000, 2000);
  std::vector<DeltaLeaf> out;
  for (size_t i = 0; i < n; ++i) {
    const Vec3 lo(cell(rng), cell(rng), cell(rng) / 4);
    const double s = size(rng);
    out.push_back({Box{lo, lo + Vec3(s, s, s)}, val(rng)});
  }
  return out;
}
core::KdTreeOptions treeOptions() {
  core::KdTreeOptions o;
  o.initial_box = Box{Vec3(-64, -64, -16), Vec3(64, 64, 16)};
  o.min_cell_size_m = 0.5;
  return o;
}
}  // namespace

TEST_CASE("journal records scan back whole, and a torn or corrupt tail is cut at the last whole record", "[journal]") {
  std::vector<uint8_t> j = core::encodeJournalHeader(7);
  std::vector<size_t> ends;
  for (uint8_t k = 0; k < 5; ++k) {
    const auto r = core::encodeJournalRecord(payload(10 + k * 13, k));
    j.insert(j.end(), r.begin(), r.end());
    ends.push_back(j.size());
  }
  const auto all = core::scanJournal(j);
  REQUIRE(all.valid_header);
  CHECK(all.generation == 7);
  REQUIRE(all.records.size() == 5);
  CHECK(all.torn_bytes == 0);
  for (uint8_t k = 0; k < 5; ++k) {
    const auto [off, len] = all.records[k];
    CHECK(std::vector<uint8_t>(j.begin() + off, j.begin() + off + len) == payload(10 + k * 13, k));
  }
  // every cut: the records wholly before it survive, nothing else
  for (size_t cut = core::kJournalHeaderBytes; cut <= j.size(); ++cut) {
    const auto s = core::scanJournal(std::span<const uint8_t>(j.data(), cut));
    size_t whole = 0;
    while (whole < ends.size() && ends[whole] <= cut) ++whole;
    REQUIRE(s.records.size() == whole);
    CHECK(s.good_end == (whole ? ends[whole - 1] : core::kJournalHeaderBytes));
    CHECK(s.good_end + s.torn_bytes == cut);
  }
  // every bit flip in a record ends the journal there (the CRC or the length catches it)
  for (size_t byte = ends[2]; byte < ends[3]; ++byte)
    for (int bit = 0; bit < 8; ++bit) {
      auto c = j;
      c[byte] ^= static_cast<uint8_t>(1 << bit);
      const auto s = core::scanJournal(c);
      REQUIRE(s.records.size() == 3);
      CHECK_FALSE(s.tail_error.empty());
    }
  CHECK_FALSE(core::scanJournal(payload(40, 1)).valid_header);  // not a journal
  CHECK_FALSE(core::scanJournal(std::span<const uint8_t>(j.data(), 15)).valid_header);
}

TEST_CASE("journal entries round-trip, and a malformed entry is refused naming what is wrong", "[journal]") {
  std::mt19937 rng(3);
  core::JournalEntry e;
  e.kind = core::JournalEntry::Kind::kDelta;
  e.vehicle = 2;
  e.seq = 11;
  e.token = 5;
  e.base_version = (uint64_t(1) << 32) | 4;
  e.version = (uint64_t(1) << 32) | 9;
  e.leaves = randomLeaves(rng, 20);
  const auto b = core::encodeJournalEntry(e);
  const auto d = core::decodeJournalEntry(b);
  CHECK(d.kind == e.kind);
  CHECK(d.vehicle == 2);
  CHECK(d.seq == 11);
  CHECK(d.token == 5);
  CHECK(d.base_version == e.base_version);
  CHECK(d.version == e.version);
  REQUIRE(d.leaves.size() == 20);
  for (size_t i = 0; i < 20; ++i) {
    CHECK(d.leaves[i].box.lo == e.leaves[i].box.lo);
    CHECK(d.leaves[i].box.hi == e.leaves[i].box.hi);
    CHECK(d.leaves[i].value == e.leaves[i].value);
  }
  auto bad = b;
  bad[0] = 9;
  CHECK_THROWS_WITH(core::decodeJournalEntry(bad), Catch::Contains("unknown kind 9"));
  CHECK_THROWS_WITH(core::decodeJournalEntry(std::span<const uint8_t>(b.data(), b.size() - 1)),
                    Catch::Contains("20 leaves announced"));
  e.leaves[3].box.hi = e.leaves[3].box.lo;
  CHECK_THROWS_WITH(core::decodeJournalEntry(core::encodeJournalEntry(e)), Catch::Contains("leaf 3"));
}

TEST_CASE("a journal file recovers its records, cuts a torn tail, and appends after the last whole record",
          "[journal]") {
  const std::string dir = tmpDir("file");
  const std::string path = dir + "/j";
  {
    io::JournalFile j(path);
    const auto r = j.recover();
    CHECK_FALSE(r.existed);
    j.reset(3);
    for (uint8_t k = 0; k < 4; ++k) j.append(payload(100, k));
    j.sync();
  }
  // a crash in the middle of a fifth record
  {
    auto bytes = *io::readFile(path);
    const auto rec = core::encodeJournalRecord(payload(100, 4));
    bytes.insert(bytes.end(), rec.begin(), rec.begin() + 50);
    io::atomicWriteFile(path, bytes);
  }
  io::JournalFile j(path);
  const auto r = j.recover();
  CHECK(r.existed);
  CHECK(r.generation == 3);
  REQUIRE(r.records.size() == 4);
  CHECK(r.records[3] == payload(100, 3));
  CHECK(r.torn_bytes == 50);
  j.append(payload(100, 9));
  j.sync();
  io::JournalFile again(path);
  const auto r2 = again.recover();
  REQUIRE(r2.records.size() == 5);
  CHECK(r2.records[4] == payload(100, 9));
  CHECK(r2.torn_bytes == 0);
  // something else in its place is moved aside, not replayed
  io::atomicWriteFile(path, std::string("not a journal at all\n"));
  io::JournalFile other(path);
  const auto r3 = other.recover();
  CHECK(r3.foreign);
  CHECK(r3.records.empty());
  CHECK(std::filesystem::exists(r3.quarantined_to));
  std::filesystem::remove_all(dir);
}

// The merger's recovery, as map_merger does it: the saved shared map, then
// every journaled delta (a duplicate by version changes nothing).
namespace {
core::SharedMap recoverShared(const std::vector<uint8_t>& saved, std::span<const uint8_t> journal,
                              const core::KdTreeOptions& o) {
  core::SharedMap m = core::decodeShared(saved, o).map;
  const auto s = core::scanJournal(journal);
  for (const auto& [off, len] : s.records) {
    const auto e = core::decodeJournalEntry(journal.subspan(off, len));
    (void)m.apply(e.vehicle, e.base_version, e.version, e.leaves);
  }
  return m;
}
}  // namespace

TEST_CASE("merger crash at 200 random moments: every synced delta comes back once, none is lost or doubled",
          "[journal]") {
  const auto o = treeOptions();
  std::mt19937 rng(42);
  for (int trial = 0; trial < 200; ++trial) {
    core::SharedMap live(o, o);
    std::vector<uint8_t> saved = core::encodeShared(live, 1);
    std::vector<uint8_t> journal = core::encodeJournalHeader(1);
    std::vector<uint64_t> version(4, 0);
    // the state as of the last sync (what an ack promised), and the journal up to it
    core::SharedMap acked = live;
    size_t synced = journal.size();
    bool stale_journal = false;  // a crash between saving the map and emptying the journal
    const int steps = std::uniform_int_distribution<int>(1, 40)(rng);
    for (int s = 0; s < steps; ++s) {
      const uint32_t v = std::uniform_int_distribution<uint32_t>(1, 3)(rng);
      const auto leaves = randomLeaves(rng, std::uniform_int_distribution<size_t>(1, 12)(rng));
      const uint64_t base = version[v], next = base + 1 + std::uniform_int_distribution<uint64_t>(0, 3)(rng);
      REQUIRE(live.apply(v, base, next, leaves) == core::DeltaResult::kApplied);
      version[v] = next;
      const auto rec = core::encodeJournalRecord(
          core::encodeJournalEntry(core::JournalEntry::Kind::kDelta, v, s, 1, base, next, leaves));
      journal.insert(journal.end(), rec.begin(), rec.end());
      synced = journal.size();
      acked = live;
      if (std::uniform_int_distribution<int>(0, 9)(rng) == 0) {  // a save
        saved = core::encodeShared(live, 1);
        if (std::uniform_int_distribution<int>(0, 2)(rng) == 0) {
          stale_journal = true;  // crashed right after the save: the old journal is still there
          break;
        }
        journal = core::encodeJournalHeader(1);
        synced = journal.size();
      }
    }
    // the crash: a delta appended but not yet synced leaves any prefix of its record (all of it:
    // applied, never acknowledged; the vehicle's retry is then a DUPLICATE, which it takes as applied)
    core::SharedMap expect = acked;
    if (!stale_journal) {
      const auto leaves = randomLeaves(rng, 5);
      const auto extra = core::encodeJournalRecord(
          core::encodeJournalEntry(core::JournalEntry::Kind::kDelta, 1, 99, 1, version[1], version[1] + 1, leaves));
      const auto cut = std::uniform_int_distribution<size_t>(0, extra.size())(rng);
      journal.insert(journal.end(), extra.begin(), extra.begin() + static_cast<long>(cut));
      if (cut == extra.size()) (void)expect.apply(1, version[1], version[1] + 1, leaves);
    }
    const auto back = recoverShared(saved, journal, o);
    INFO("trial " << trial << ", synced " << synced << " of " << journal.size() << " bytes");
    for (uint32_t v = 1; v <= 3; ++v) CHECK(back.vehicleVersion(v) == expect.vehicleVersion(v));
    CHECK(back.vehicleVersion(1) >= acked.vehicleVersion(1));
    CHECK(back.shared().sameFunction(expect.shared()));
    CHECK(back.shared().sameFunction(back.expected()));
    // recovering twice (a crash during recovery, after the map was saved) gives the same
    const auto twice = recoverShared(core::encodeShared(back, 1), journal, o);
    CHECK(twice.shared().sameFunction(expect.shared()));
  }
}

TEST_CASE("global mapper crash at 200 random moments: the map comes back as of its last sync, by generation",
          "[journal]") {
  core::GlobalStageOptions g;
  g.tree = treeOptions();
  g.tree.add_mode = core::AddMode::kAdd;  // not idempotent: a snapshot replayed twice would show
  g.conglomerate_every = 3;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    core::GlobalPipeline live(g);
    uint64_t gen = 1;
    std::vector<uint8_t> saved = core::encodeMap(live.tree(), "journal_generation=1\n");
    std::vector<uint8_t> journal = core::encodeJournalHeader(1);
    // the map after each record of the current journal (0: as saved), and the bytes synced
    std::vector<core::KdTree> after{live.tree()};
    size_t synced_bytes = journal.size(), synced_records = 0;
    const int steps = std::uniform_int_distribution<int>(1, 30)(rng);
    bool stale = false;
    for (int s = 0; s < steps; ++s) {
      std::vector<core::ValuedBox> boxes;
      for (const auto& l : randomLeaves(rng, std::uniform_int_distribution<size_t>(1, 10)(rng)))
        boxes.push_back({l.box, l.value / 100});
      const bool evicted = std::uniform_int_distribution<int>(0, 3)(rng) == 0;
      if (evicted)
        live.applyEvicted(boxes);
      else
        live.applyWindow(boxes);
      std::vector<DeltaLeaf> leaves;
      for (const auto& b : boxes) leaves.push_back({b.box, b.value});
      const auto rec = core::encodeJournalRecord(core::encodeJournalEntry(
          evicted ? core::JournalEntry::Kind::kEvicted : core::JournalEntry::Kind::kWindow, 1, 0, 0, 0, 0, leaves));
      journal.insert(journal.end(), rec.begin(), rec.end());
      after.push_back(live.tree());
      if (std::uniform_int_distribution<int>(0, 2)(rng) == 0) {  // a delta leaves: synced first
        synced_bytes = journal.size();
        synced_records = after.size() - 1;
      }
      if (std::uniform_int_distribution<int>(0, 7)(rng) == 0) {  // a save
        ++gen;
        saved = core::encodeMap(live.tree(), "journal_generation=" + std::to_string(gen) + "\n");
        if (std::uniform_int_distribution<int>(0, 2)(rng) == 0) {
          stale = true;  // crashed before the journal was emptied: generation gen - 1 stays
          break;
        }
        journal = core::encodeJournalHeader(gen);
        after.assign(1, live.tree());
        synced_bytes = journal.size();
        synced_records = 0;
      }
    }
    // the crash keeps what was synced and any prefix of what was appended after it
    if (!stale) journal.resize(std::uniform_int_distribution<size_t>(synced_bytes, journal.size())(rng));
    // recovery as global_mapper does it
    auto d = core::decodeMap(saved);
    core::GlobalPipeline back(g);
    back.tree() = std::move(d.tree);
    const uint64_t map_gen = std::stoull(d.metadata.substr(d.metadata.find('=') + 1));
    const auto s = core::scanJournal(journal);
    REQUIRE(s.valid_header);
    INFO("trial " << trial);
    if (stale) {
      CHECK(s.generation + 1 == map_gen);  // not replayed: the map holds it
      CHECK(back.tree().sameFunction(live.tree()));
      continue;
    }
    REQUIRE(s.generation == map_gen);
    for (const auto& [off, len] : s.records) {
      const auto e = core::decodeJournalEntry(std::span<const uint8_t>(journal).subspan(off, len));
      std::vector<core::ValuedBox> b;
      for (const auto& l : e.leaves) b.push_back({l.box, l.value});
      if (e.kind == core::JournalEntry::Kind::kEvicted)
        back.applyEvicted(b);
      else
        back.applyWindow(b);
    }
    REQUIRE(s.records.size() >= synced_records);  // nothing synced is lost
    CHECK(back.tree().sameFunction(after[s.records.size()]));
  }
}

TEST_CASE(
    "background writer: files written atomically off the caller's thread, the oldest dropped when too many wait, "
    "errors reported",
    "[unit][io]") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("helimap_bgw_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::vector<std::string> after;
  std::mutex after_m;
  {
    io::BackgroundWriter w(2, [&](const std::string& p) {
      std::lock_guard<std::mutex> l(after_m);
      after.push_back(p);
    });
    for (int i = 0; i < 5; ++i)
      w.write((dir / ("f" + std::to_string(i))).string(), std::vector<uint8_t>(1000, uint8_t(i)));
    w.flush();
    const auto r = w.take();
    // 5 written at once with 2 allowed to wait: the writer took some before the rest came, so between
    // 0 and 3 were dropped, always the oldest waiting; the last is always written
    CHECK(r.written + r.dropped == 5);
    CHECK(r.written >= 2);
    CHECK(r.errors.empty());
    CHECK(fs::file_size(dir / "f4") == 1000);
    CHECK(io::readFile((dir / "f4").string())->at(999) == 4);
    CHECK(after.size() == r.written);
    CHECK(w.take().written == 0);  // take() empties the report
    // a file that cannot be written (its parent is a file): reported with its path, the writer goes on
    w.write((dir / "f4" / "x").string(), {1, 2, 3});
    w.write((dir / "f5").string(), {7});
    w.flush();
    const auto r2 = w.take();
    REQUIRE(r2.errors.size() == 1);
    CHECK(r2.errors[0].find("f4/x") != std::string::npos);
    CHECK(r2.written == 1);
    // destroyed with work waiting: it is written first
    for (int i = 0; i < 2; ++i) w.write((dir / ("g" + std::to_string(i))).string(), std::vector<uint8_t>(100000, 1));
  }
  CHECK(fs::file_size(dir / "g1") == 100000);
  fs::remove_all(dir);
}

TEST_CASE("a file written atomically over a FIFO or a device goes into it and leaves it what it was",
          "[journal][files]") {
  namespace fs = std::filesystem;
  const std::string dir = "/tmp/helimap_atomic_" + std::to_string(::getpid());
  fs::remove_all(dir);
  fs::create_directories(dir);
  // a FIFO stands for /dev/null or /dev/stdout (as root, renaming a temporary over /dev/null would replace it)
  const std::string fifo = dir + "/pipe";
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  std::string got;
  std::thread reader([&] {
    std::ifstream in(fifo);
    std::getline(in, got);
  });
  io::atomicWriteFile(fifo, std::string("through the pipe\n"));
  reader.join();
  CHECK(got == "through the pipe");
  CHECK(fs::is_fifo(fifo));
  // a directory is refused by name; a regular file is replaced whole
  CHECK_THROWS_WITH(io::atomicWriteFile(dir, std::string("x")), Catch::Contains(dir));
  io::atomicWriteFile(dir + "/f", std::string("one"));
  io::atomicWriteFile(dir + "/f", std::string("two"));
  CHECK(fs::is_regular_file(dir + "/f"));
  CHECK(fs::file_size(dir + "/f") == 3);
  fs::remove_all(dir);
}

#include "helimap/core/journal.hpp"

#include "helimap/core/bytes.hpp"
#include "helimap/core/map_codec.hpp"

#include <cmath>
#include <cstring>

namespace helimap::core {

namespace {
constexpr char kMagic[8] = {'H', 'M', 'J', 'R', 'N', 'L', '0', '1'};
constexpr size_t kEntryHead = 1 + 4 + 8 * 4 + 4;
constexpr size_t kLeafBytes = 6 * 8 + 4;
}  // namespace

std::vector<uint8_t> encodeJournalHeader(uint64_t generation) {
  std::vector<uint8_t> b(kMagic, kMagic + 8);
  bytes::put<uint64_t>(b, generation);
  return b;
}

std::vector<uint8_t> encodeJournalRecord(std::span<const uint8_t> payload) {
  if (payload.size() > kJournalMaxRecord) throw std::invalid_argument("journal record larger than 1 GiB");
  std::vector<uint8_t> b;
  b.reserve(kJournalRecordOverhead + payload.size());
  bytes::put<uint32_t>(b, static_cast<uint32_t>(payload.size()));
  bytes::put<uint32_t>(b, crc32(payload));
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

JournalScan scanJournal(std::span<const uint8_t> b) {
  JournalScan s;
  if (b.size() < kJournalHeaderBytes || std::memcmp(b.data(), kMagic, 8) != 0) return s;
  s.valid_header = true;
  std::memcpy(&s.generation, b.data() + 8, 8);
  size_t pos = kJournalHeaderBytes;
  while (pos < b.size()) {
    if (b.size() - pos < kJournalRecordOverhead) {
      s.tail_error = "a record header cut short";
      break;
    }
    uint32_t len = 0, crc = 0;
    std::memcpy(&len, b.data() + pos, 4);
    std::memcpy(&crc, b.data() + pos + 4, 4);
    if (len > kJournalMaxRecord) {
      s.tail_error = "a record length of " + std::to_string(len) + " bytes";
      break;
    }
    if (b.size() - pos - kJournalRecordOverhead < len) {
      s.tail_error = "a record cut short (" + std::to_string(len) + " bytes announced, " +
                     std::to_string(b.size() - pos - kJournalRecordOverhead) + " present)";
      break;
    }
    const auto payload = b.subspan(pos + kJournalRecordOverhead, len);
    if (crc32(payload) != crc) {
      s.tail_error = "a record with a bad CRC";
      break;
    }
    s.records.emplace_back(pos + kJournalRecordOverhead, len);
    pos += kJournalRecordOverhead + len;
  }
  s.good_end = pos < b.size() ? pos : b.size();
  s.torn_bytes = b.size() - s.good_end;
  return s;
}

std::vector<uint8_t> encodeJournalEntry(JournalEntry::Kind kind, uint32_t vehicle, uint64_t seq, uint64_t token,
                                        uint64_t base_version, uint64_t version, std::span<const DeltaLeaf> leaves) {
  std::vector<uint8_t> b;
  b.reserve(kEntryHead + leaves.size() * kLeafBytes);
  bytes::put<uint8_t>(b, static_cast<uint8_t>(kind));
  bytes::put<uint32_t>(b, vehicle);
  bytes::put<uint64_t>(b, seq);
  bytes::put<uint64_t>(b, token);
  bytes::put<uint64_t>(b, base_version);
  bytes::put<uint64_t>(b, version);
  bytes::put<uint32_t>(b, static_cast<uint32_t>(leaves.size()));
  for (const auto& l : leaves) {
    for (int a = 0; a < 3; ++a) bytes::put<double>(b, l.box.lo[a]);
    for (int a = 0; a < 3; ++a) bytes::put<double>(b, l.box.hi[a]);
    bytes::put<int32_t>(b, l.value);
  }
  return b;
}

std::vector<uint8_t> encodeJournalEntry(const JournalEntry& e) {
  return encodeJournalEntry(e.kind, e.vehicle, e.seq, e.token, e.base_version, e.version, e.leaves);
}

JournalEntry decodeJournalEntry(std::span<const uint8_t> p) {
  constexpr const char* what = "journal entry";
  size_t pos = 0;
  JournalEntry e;
  const auto kind = bytes::get<uint8_t>(p, pos, what);
  if (kind < 1 || kind > 3) throw MapFormatError("journal entry: unknown kind " + std::to_string(kind));
  e.kind = static_cast<JournalEntry::Kind>(kind);
  e.vehicle = bytes::get<uint32_t>(p, pos, what);
  e.seq = bytes::get<uint64_t>(p, pos, what);
  e.token = bytes::get<uint64_t>(p, pos, what);
  e.base_version = bytes::get<uint64_t>(p, pos, what);
  e.version = bytes::get<uint64_t>(p, pos, what);
  const auto n = bytes::get<uint32_t>(p, pos, what);
  if ((p.size() - pos) != uint64_t(n) * kLeafBytes)
    throw MapFormatError("journal entry: " + std::to_string(n) + " leaves announced, " +
                         std::to_string(p.size() - pos) + " bytes of leaves present");
  e.leaves.resize(n);
  for (uint32_t i = 0; i < n; ++i) {
    auto& l = e.leaves[i];
    for (int a = 0; a < 3; ++a) l.box.lo[a] = bytes::get<double>(p, pos, what);
    for (int a = 0; a < 3; ++a) l.box.hi[a] = bytes::get<double>(p, pos, what);
    l.value = bytes::get<int32_t>(p, pos, what);
    if (!l.box.lo.allFinite() || !l.box.hi.allFinite() || !l.box.valid())
      throw MapFormatError("journal entry: leaf " + std::to_string(i) + " is not a finite box with lo < hi");
  }
  return e;
}

}  // namespace helimap::core

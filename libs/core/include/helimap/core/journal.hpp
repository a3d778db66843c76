// The write-ahead journal of a map (docs/formats.md, "Journal"): what a
// process applied since its last saved map, appended and fsynced before it is
// acknowledged, replayed on top of the saved map at start, and emptied when
// the map is saved again.
//
// A journal is a 16-byte header (magic "HMJRNL01", then the generation, u64
// LE) followed by records: payload length (u32 LE), CRC-32 of the payload
// (u32 LE), payload. The generation ties a journal to the saved map it
// follows: a map saved with generation G is followed by a journal of
// generation G; a journal of an older generation was already in the map (a
// crash between saving the map and emptying the journal) and is discarded.
// A record cut short or with a bad CRC ends the journal (a crash during an
// append): what follows it is dropped, what precedes it is kept.
//
// Pure: bytes in, bytes out. The file side is io::JournalFile.
#pragma once

#include "helimap/core/shared_map.hpp"

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace helimap::core {

inline constexpr size_t kJournalHeaderBytes = 16;
inline constexpr size_t kJournalRecordOverhead = 8;
inline constexpr uint32_t kJournalMaxRecord = 1u << 30;  // one record: at most 1 GiB

std::vector<uint8_t> encodeJournalHeader(uint64_t generation);
// length, CRC, payload: append the result to a journal
std::vector<uint8_t> encodeJournalRecord(std::span<const uint8_t> payload);

struct JournalScan {
  bool valid_header = false;  // false: not a journal (or shorter than a header); nothing else is set
  uint64_t generation = 0;
  // [offset, size) of each good record's payload in the scanned bytes
  std::vector<std::pair<size_t, size_t>> records;
  size_t good_end = 0;     // bytes up to the end of the last good record (the header when none)
  size_t torn_bytes = 0;   // bytes after good_end (a torn or corrupt tail)
  std::string tail_error;  // why the tail was dropped ("" when none)
};
// Never throws: every record up to the first bad one.
JournalScan scanJournal(std::span<const uint8_t> bytes);

// One journaled map change. kDelta: a vehicle's MapDelta as the merger
// applied it; kWindow / kEvicted: a LocalMapSnapshot's boxes as a global
// mapper applied them (Pipeline::applyWindow / applyEvicted).
struct JournalEntry {
  enum class Kind : uint8_t { kDelta = 1, kWindow = 2, kEvicted = 3 };
  Kind kind = Kind::kDelta;
  uint32_t vehicle = 0;
  uint64_t seq = 0, token = 0, base_version = 0, version = 0;
  std::vector<DeltaLeaf> leaves;
};
std::vector<uint8_t> encodeJournalEntry(const JournalEntry& e);
std::vector<uint8_t> encodeJournalEntry(JournalEntry::Kind kind, uint32_t vehicle, uint64_t seq, uint64_t token,
                                        uint64_t base_version, uint64_t version, std::span<const DeltaLeaf> leaves);
// Throws MapFormatError naming what is wrong (an unknown kind, a count that
// does not match the size, a non-finite or inverted box).
JournalEntry decodeJournalEntry(std::span<const uint8_t> payload);

}  // namespace helimap::core

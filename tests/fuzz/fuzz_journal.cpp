// The write-ahead journal: any bytes scan to whole records up to the first
// bad one (never past the end); each record's entry decodes or is refused;
// what decodes encodes back to the same bytes.
#include "helimap/core/journal.hpp"
#include "helimap/core/map_codec.hpp"

#include <cstdlib>

using namespace helimap::core;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::span<const uint8_t> in(data, size);
  const auto s = scanJournal(in);
  if (s.valid_header && s.good_end + s.torn_bytes != size) std::abort();
  for (const auto& [off, len] : s.records) {
    if (off + len > size) std::abort();
    try {
      const auto e = decodeJournalEntry(in.subspan(off, len));
      const auto b = encodeJournalEntry(e);
      if (b.size() != len || !std::equal(b.begin(), b.end(), in.begin() + static_cast<long>(off))) std::abort();
    } catch (const MapFormatError&) {
    }
  }
  // the bytes as one entry, too
  try {
    (void)decodeJournalEntry(in);
  } catch (const MapFormatError&) {
  }
  return 0;
}

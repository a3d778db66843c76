#include "helimap/mcap/mcap.hpp"

#include "helimap/core/map_codec.hpp"

#include <zstd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <tuple>

namespace helimap::mcap {
namespace {

constexpr char kMagic[8] = {'\x89', 'M', 'C', 'A', 'P', '0', '\r', '\n'};
enum Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};
constexpr uint64_t kMaxChunk = uint64_t(1) << 28;  // 256 MiB uncompressed: a larger claim is refused

// little-endian encoders
void u8(std::string& o, uint8_t v) {
  o.push_back(static_cast<char>(v));
}
template <class T>
void le(std::string& o, T v) {
  for (size_t i = 0; i < sizeof(T); ++i) o.push_back(static_cast<char>((static_cast<uint64_t>(v) >> (8 * i)) & 0xff));
}
void str(std::string& o, const std::string& s) {
  le<uint32_t>(o, static_cast<uint32_t>(s.size()));
  o += s;
}
std::string record(uint8_t op, const std::string& content) {
  std::string r;
  u8(r, op);
  le<uint64_t>(r, content.size());
  return r + content;
}

// a checked little-endian decoder over [p, end)
struct In {
  const char* p;
  const char* end;
  uint64_t base;  // file offset of p at construction, for messages
  const char* start;
  [[nodiscard]] uint64_t at() const { return base + static_cast<uint64_t>(p - start); }
  [[noreturn]] void fail(const std::string& what) const {
    throw Error("mcap: " + what + " at byte " + std::to_string(at()));
  }
  void need(uint64_t n, const char* what) const {
    if (static_cast<uint64_t>(end - p) < n) fail(std::string(what) + " runs past the end of its record");
  }
  template <class T>
  T get(const char* what) {
    need(sizeof(T), what);
    uint64_t v = 0;
    for (size_t i = 0; i < sizeof(T); ++i) v |= uint64_t(static_cast<uint8_t>(p[i])) << (8 * i);
    p += sizeof(T);
    return static_cast<T>(v);
  }
  std::string bytes(uint64_t n, const char* what) {
    need(n, what);
    std::string s(p, n);
    p += n;
    return s;
  }
  std::string string(const char* what) { return bytes(get<uint32_t>(what), what); }
};

std::map<std::string, std::string> stringMap(In& in) {
  const uint32_t n = in.get<uint32_t>("a map's length");
  in.need(n, "a map");
  In m{in.p, in.p + n, in.at(), in.p};
  in.p += n;
  std::map<std::string, std::string> out;
  while (m.p < m.end) {
    std::string k = m.string("a map key");
    out[k] = m.string("a map value");
  }
  return out;
}

std::string schemaRecord(const Schema& s) {
  std::string c;
  le<uint16_t>(c, s.id);
  str(c, s.name);
  str(c, s.encoding);
  str(c, s.data);
  return record(kSchema, c);
}

std::string channelRecord(const Channel& ch) {
  std::string c;
  le<uint16_t>(c, ch.id);
  le<uint16_t>(c, ch.schema_id);
  str(c, ch.topic);
  str(c, ch.message_encoding);
  std::string m;
  for (const auto& [k, v] : ch.metadata) {
    str(m, k);
    str(m, v);
  }
  str(c, m);
  return record(kChannel, c);
}

}  // namespace

uint32_t crc32(const void* data, size_t n, uint32_t crc) {
  return core::crc32({static_cast<const uint8_t*>(data), n}, crc);  // the same CRC-32 as the saved maps'
}

// ---- writer -------------------------------------------------------------------

Writer::Writer(const std::string& path, const WriterOptions& o) : opt_(o) {
  f_ = std::fopen(path.c_str(), "wb");
  if (f_ == nullptr) throw Error("mcap: cannot create " + path + ": " + std::strerror(errno));
  try {
    put(std::string(kMagic, 8));
    std::string h;
    str(h, opt_.profile);
    str(h, "helimap");
    put(record(kHeader, h));
  } catch (...) {
    std::fclose(f_);
    f_ = nullptr;
    throw;
  }
}

Writer::~Writer() {
  try {
    close();
  } catch (...) {  // a destructor must not throw; close() reports to callers that call it
  }
}

void Writer::put(const std::string& bytes) {
  if (std::fwrite(bytes.data(), 1, bytes.size(), f_) != bytes.size())
    throw Error(std::string("mcap: write failed: ") + std::strerror(errno));
  offset_ += bytes.size();
  if (!data_ended_) data_crc_ = crc32(bytes.data(), bytes.size(), data_crc_);  // the data section: from the magic on
}

uint16_t Writer::addSchema(const std::string& name, const std::string& encoding, const std::string& data) {
  if (schemas_.size() >= 65534) throw Error("mcap: too many schemas");
  Schema s{static_cast<uint16_t>(schemas_.size() + 1), name, encoding, data};  // id 0 means "no schema"
  put(schemaRecord(s));
  schemas_.push_back(s);
  return s.id;
}

uint16_t Writer::addChannel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                            const std::map<std::string, std::string>& metadata) {
  if (channels_.size() >= 65535) throw Error("mcap: too many channels");
  if (schema_id > schemas_.size()) throw Error("mcap: channel " + topic + " names an unknown schema");
  Channel ch{static_cast<uint16_t>(channels_.size()), schema_id, topic, message_encoding, metadata};
  put(channelRecord(ch));
  channels_.push_back(ch);
  sequence_.push_back(0);
  channel_count_.push_back(0);
  return ch.id;
}

void Writer::write(uint16_t channel_id, uint64_t log_time, uint64_t publish_time, const void* data, size_t size) {
  if (closed_) throw Error("mcap: write after close");
  if (channel_id >= channels_.size()) throw Error("mcap: message on an unknown channel");
  if (chunk_open_ && (chunk_.size() >= opt_.chunk_bytes ||
                      static_cast<double>(log_time - std::min(log_time, chunk_start_)) > opt_.chunk_s * 1e9))
    flush();
  std::string c;
  le<uint16_t>(c, channel_id);
  le<uint32_t>(c, sequence_[channel_id]++);
  le<uint64_t>(c, log_time);
  le<uint64_t>(c, publish_time);
  c.append(static_cast<const char*>(data), size);
  if (!chunk_open_) {
    chunk_open_ = true;
    chunk_start_ = log_time;
    chunk_end_ = log_time;
  }
  chunk_start_ = std::min(chunk_start_, log_time);
  chunk_end_ = std::max(chunk_end_, log_time);
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  chunk_ += record(kMessage, c);
  ++channel_count_[channel_id];
  ++message_count_;
  start_ = std::min(start_, log_time);
  end_ = std::max(end_, log_time);
}

void Writer::flush() {
  if (closed_) return;
  if (chunk_open_) {
    std::string z(ZSTD_compressBound(chunk_.size()), '\0');
    const size_t zn = ZSTD_compress(z.data(), z.size(), chunk_.data(), chunk_.size(), opt_.zstd_level);
    if (ZSTD_isError(zn)) throw Error(std::string("mcap: zstd: ") + ZSTD_getErrorName(zn));
    z.resize(zn);
    std::string c;
    le<uint64_t>(c, chunk_start_);
    le<uint64_t>(c, chunk_end_);
    le<uint64_t>(c, chunk_.size());
    le<uint32_t>(c, crc32(chunk_.data(), chunk_.size()));
    str(c, "zstd");
    le<uint64_t>(c, z.size());
    c += z;
    const uint64_t chunk_at = offset_;
    const std::string rec = record(kChunk, c);
    put(rec);
    // one Message Index per channel in the chunk
    std::string idx;
    std::string offsets;
    for (const auto& [ch, entries] : chunk_index_) {
      std::string e;
      for (const auto& [t, off] : entries) {
        le<uint64_t>(e, t);
        le<uint64_t>(e, off);
      }
      std::string m;
      le<uint16_t>(m, ch);
      str(m, e);
      le<uint16_t>(offsets, ch);
      le<uint64_t>(offsets, offset_ + idx.size());
      idx += record(kMessageIndex, m);
    }
    put(idx);
    std::string ci;
    le<uint64_t>(ci, chunk_start_);
    le<uint64_t>(ci, chunk_end_);
    le<uint64_t>(ci, chunk_at);
    le<uint64_t>(ci, rec.size());
    str(ci, offsets);
    le<uint64_t>(ci, idx.size());
    str(ci, "zstd");
    le<uint64_t>(ci, z.size());
    le<uint64_t>(ci, chunk_.size());
    chunk_indexes_ += record(kChunkIndex, ci);
    ++chunk_count_;
    chunk_.clear();
    chunk_index_.clear();
    chunk_open_ = false;
  }
  if (std::fflush(f_) != 0) throw Error(std::string("mcap: flush failed: ") + std::strerror(errno));
}

void Writer::close() {
  if (closed_ || f_ == nullptr) return;
  try {
    finish();
  } catch (...) {
    closed_ = true;
    std::fclose(f_);
    f_ = nullptr;
    throw;
  }
}

void Writer::finish() {
  flush();
  closed_ = true;
  data_ended_ = true;
  std::string de;
  le<uint32_t>(de, data_crc_);
  put(record(kDataEnd, de));
  // the summary: a copy of every schema and channel, the statistics, the chunk indexes
  const uint64_t summary_start = offset_;
  std::string summary;
  std::vector<std::tuple<uint8_t, uint64_t, uint64_t>> groups;
  auto group = [&](uint8_t op, const std::string& recs) {
    if (recs.empty()) return;
    groups.emplace_back(op, summary_start + summary.size(), recs.size());
    summary += recs;
  };
  std::string g;
  for (const auto& s : schemas_) g += schemaRecord(s);
  group(kSchema, g);
  g.clear();
  for (const auto& ch : channels_) g += channelRecord(ch);
  group(kChannel, g);
  std::string st;
  le<uint64_t>(st, message_count_);
  le<uint16_t>(st, static_cast<uint16_t>(schemas_.size()));
  le<uint32_t>(st, static_cast<uint32_t>(channels_.size()));
  le<uint32_t>(st, 0);  // attachments
  le<uint32_t>(st, 0);  // metadata
  le<uint32_t>(st, chunk_count_);
  le<uint64_t>(st, message_count_ ? start_ : 0);
  le<uint64_t>(st, message_count_ ? end_ : 0);
  std::string counts;
  for (size_t i = 0; i < channels_.size(); ++i) {
    le<uint16_t>(counts, static_cast<uint16_t>(i));
    le<uint64_t>(counts, channel_count_[i]);
  }
  str(st, counts);
  group(kStatistics, record(kStatistics, st));
  group(kChunkIndex, chunk_indexes_);
  const uint64_t offsets_start = summary_start + summary.size();
  for (const auto& [op, at, len] : groups) {
    std::string c;
    u8(c, op);
    le<uint64_t>(c, at);
    le<uint64_t>(c, len);
    summary += record(kSummaryOffset, c);
  }
  std::string footer;
  u8(footer, kFooter);
  le<uint64_t>(footer, 20);
  le<uint64_t>(footer, summary_start);
  le<uint64_t>(footer, offsets_start);
  const std::string covered = summary + footer;
  le<uint32_t>(footer, crc32(covered.data(), covered.size()));
  put(summary);
  put(footer);
  put(std::string(kMagic, 8));
  const bool ok = std::fflush(f_) == 0;
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  if (!ok || !closed) throw Error(std::string("mcap: closing the file failed: ") + std::strerror(errno));
}

// ---- reader -------------------------------------------------------------------

namespace {

struct DataEndSeen {
  bool seen = false;
  uint64_t at = 0;  // file offset of the Data End record
  uint32_t crc = 0;
};

void parseRecords(In in, File& f, bool allow_truncated, bool in_chunk, DataEndSeen& data_end);

void onRecord(uint8_t op, In c, File& f, bool allow_truncated, bool in_chunk, DataEndSeen& data_end) {
  switch (op) {
    case kHeader:
      if (in_chunk) c.fail("a Header inside a chunk");
      f.profile = c.string("the header's profile");
      f.library = c.string("the header's library");
      break;
    case kSchema: {
      Schema s;
      s.id = c.get<uint16_t>("a schema id");
      s.name = c.string("a schema name");
      s.encoding = c.string("a schema encoding");
      s.data = c.string("a schema's data");
      if (s.id == 0) c.fail("schema id 0");
      f.schemas[s.id] = s;
      break;
    }
    case kChannel: {
      Channel ch;
      ch.id = c.get<uint16_t>("a channel id");
      ch.schema_id = c.get<uint16_t>("a channel's schema id");
      ch.topic = c.string("a channel topic");
      ch.message_encoding = c.string("a channel's message encoding");
      ch.metadata = stringMap(c);
      if (ch.schema_id != 0 && !f.schemas.count(ch.schema_id))
        c.fail("channel " + ch.topic + " names schema " + std::to_string(ch.schema_id) + ", never defined");
      f.channels[ch.id] = ch;
      break;
    }
    case kMessage: {
      Message m;
      m.channel_id = c.get<uint16_t>("a message's channel");
      m.sequence = c.get<uint32_t>("a message's sequence");
      m.log_time = c.get<uint64_t>("a message's log time");
      m.publish_time = c.get<uint64_t>("a message's publish time");
      if (!f.channels.count(m.channel_id))
        c.fail("a message on channel " + std::to_string(m.channel_id) + ", never defined");
      m.data.assign(c.p, c.end);
      f.messages.push_back(std::move(m));
      break;
    }
    case kChunk: {
      if (in_chunk) c.fail("a chunk inside a chunk");
      c.get<uint64_t>("a chunk's start time");
      c.get<uint64_t>("a chunk's end time");
      const uint64_t size = c.get<uint64_t>("a chunk's size");
      const uint32_t crc = c.get<uint32_t>("a chunk's crc");
      const std::string comp = c.string("a chunk's compression");
      const uint64_t n = c.get<uint64_t>("a chunk's records length");
      c.need(n, "a chunk's records");
      if (size > kMaxChunk) c.fail("a chunk of " + std::to_string(size) + " bytes (more than 256 MiB)");
      std::string raw;
      if (comp.empty()) {
        raw.assign(c.p, n);
      } else if (comp == "zstd") {
        // the frame's own content size, where it has one, before anything is allocated
        const unsigned long long fs = ZSTD_getFrameContentSize(c.p, n);
        if (fs == ZSTD_CONTENTSIZE_ERROR) c.fail("a chunk that is not a zstd frame");
        if (fs != ZSTD_CONTENTSIZE_UNKNOWN && fs != size)
          c.fail("a chunk whose zstd frame holds " + std::to_string(fs) + " bytes where it says " +
                 std::to_string(size));
        raw.resize(size);
        const size_t got = ZSTD_decompress(raw.data(), raw.size(), c.p, n);
        if (ZSTD_isError(got))
          c.fail(std::string("a chunk that does not decompress (zstd: ") + ZSTD_getErrorName(got) + ")");
        if (got != size) c.fail("a chunk of " + std::to_string(got) + " bytes where it says " + std::to_string(size));
      } else {
        c.fail("a chunk compressed with '" + comp + "' (this reader has zstd and none)");
      }
      if (raw.size() != size) c.fail("a chunk whose records are not its stated size");
      if (crc != 0 && crc32(raw.data(), raw.size()) != crc) c.fail("a chunk whose CRC does not match");
      ++f.chunks;
      In r{raw.data(), raw.data() + raw.size(), 0, raw.data()};
      parseRecords(r, f, false, true, data_end);
      break;
    }
    case kDataEnd:
      if (in_chunk) c.fail("Data End inside a chunk");
      data_end.seen = true;
      data_end.at = c.at() - 9;
      data_end.crc = c.get<uint32_t>("Data End's CRC");
      break;
    default:
      break;  // message indexes, and records this reader does not need (the format allows unknown ones)
  }
  (void)allow_truncated;
}

void parseRecords(In in, File& f, bool allow_truncated, bool in_chunk, DataEndSeen& data_end) {
  while (in.p < in.end && !data_end.seen) {
    if (static_cast<uint64_t>(in.end - in.p) < 9) {
      if (allow_truncated && !in_chunk) return;
      in.fail("a record header cut short");
    }
    const auto op = static_cast<uint8_t>(*in.p);
    In h = in;
    h.p += 1;
    const uint64_t len = h.get<uint64_t>("a record length");
    if (static_cast<uint64_t>(in.end - h.p) < len) {
      if (allow_truncated && !in_chunk) return;  // the last record was not written whole
      in.fail("a record (opcode " + std::to_string(op) + ") of " + std::to_string(len) + " bytes past the end");
    }
    In c{h.p, h.p + len, in.base + static_cast<uint64_t>(h.p - in.start), h.p};
    if (op == kFooter) {
      if (in_chunk) in.fail("a Footer inside a chunk");
      return;
    }
    onRecord(op, c, f, allow_truncated, in_chunk, data_end);
    in.p = h.p + len;
  }
}

}  // namespace

File parse(const std::string& bytes, bool allow_truncated) {
  File f;
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    throw Error("mcap: not an MCAP file (no magic at its start)");
  const bool whole = bytes.size() >= 8 + 9 + 20 + 8 && std::memcmp(bytes.data() + bytes.size() - 8, kMagic, 8) == 0 &&
                     static_cast<uint8_t>(bytes[bytes.size() - 8 - 29]) == kFooter;
  if (!whole && !allow_truncated) throw Error("mcap: the file has no footer (a recording cut short?)");
  if (whole) {
    // the footer: summary start, summary offset start, and the CRC of the summary through those two fields
    const size_t footer = bytes.size() - 8 - 29;
    In ft{bytes.data() + footer + 1, bytes.data() + bytes.size() - 8, footer + 1, bytes.data() + footer + 1};
    const uint64_t len = ft.get<uint64_t>("the footer's length");
    const uint64_t summary_start = ft.get<uint64_t>("the footer's summary start");
    ft.get<uint64_t>("the footer's summary offset start");
    const uint32_t crc = ft.get<uint32_t>("the footer's CRC");
    if (len != 20) ft.fail("a footer of " + std::to_string(len) + " bytes (20 expected)");
    if (summary_start != 0 && crc != 0) {
      if (summary_start < 8 || summary_start > footer) ft.fail("a summary start outside the file");
      if (crc32(bytes.data() + summary_start, footer + 1 + 8 + 16 - summary_start) != crc)
        throw Error("mcap: the summary's CRC does not match (summary at byte " + std::to_string(summary_start) + ")");
    }
  }
  In in{bytes.data() + 8, bytes.data() + bytes.size() - (whole ? 8 : 0), 8, bytes.data() + 8};
  DataEndSeen data_end;
  parseRecords(in, f, allow_truncated, false, data_end);
  f.summary = whole;
  if (data_end.seen && data_end.crc != 0 && crc32(bytes.data(), data_end.at) != data_end.crc)
    throw Error("mcap: the data section's CRC does not match (Data End at byte " + std::to_string(data_end.at) + ")");
  if (whole && !data_end.seen)
    throw Error("mcap: the data section has no Data End record (at byte " + std::to_string(bytes.size()) + ")");
  return f;
}

File read(const std::string& path, bool allow_truncated) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("mcap: cannot open " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse(ss.str(), allow_truncated);
}

}  // namespace helimap::mcap

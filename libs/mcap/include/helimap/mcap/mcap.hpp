// MCAP recordings (https://mcap.dev/spec, major version 0): the writer
// helimap-record uses and the reader helimap-replay --mcap and the tests use.
// No DDS here: a message is bytes on a channel with two stamps.
//
// The writer: magic, Header (profile "", library "helimap"), then the data
// section: each Schema and Channel record as it is added (before any message
// on it), and the messages in zstd-compressed Chunks, each followed by one
// Message Index per channel in it; a chunk is closed when it holds chunk_bytes or is older than
// chunk_s, and written and flushed at once, so a crash loses only the open
// chunk (the file then has no summary; stream readers still read it, and
// Reader::open reads up to the damage). close() writes Data End, the summary
// (Schemas, Channels, Statistics, Chunk Indexes), the Summary Offsets and the
// Footer. CRCs: every chunk's (of its uncompressed records), the data section's
// (every byte from the leading magic to Data End, as the format's reference
// writers count it) and the summary's; the reader checks all three unless 0.
//
// The reader: the whole file in memory, every record checked against the
// bounds of its parent (a length past the end, a chunk whose size or CRC does
// not match, an unknown compression, a message on a channel never defined):
// each throws mcap::Error naming the offset and what was wrong.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace helimap::mcap {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Schema {
  uint16_t id = 0;
  std::string name, encoding;
  std::string data;
};

struct Channel {
  uint16_t id = 0, schema_id = 0;
  std::string topic, message_encoding;
  std::map<std::string, std::string> metadata;
};

struct Message {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0, publish_time = 0;  // ns
  std::string data;
};

// CRC-32 (IEEE 802.3, as zlib), the format's checksum.
uint32_t crc32(const void* data, size_t n, uint32_t crc = 0);

struct WriterOptions {
  size_t chunk_bytes = 1 << 20;  // uncompressed records per chunk
  double chunk_s = 1.0;          // a chunk is closed once its first message is this old (log time)
  int zstd_level = 3;
  std::string profile;  // the Header's profile ("" : none in particular)
};

class Writer {
 public:
  // Opens (creates, truncates) path; throws Error when it cannot.
  Writer(const std::string& path, const WriterOptions& o = {});
  ~Writer();  // closes (the summary is written) unless close() ran
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  uint16_t addSchema(const std::string& name, const std::string& encoding, const std::string& data);
  uint16_t addChannel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                      const std::map<std::string, std::string>& metadata = {});
  void write(uint16_t channel_id, uint64_t log_time, uint64_t publish_time, const void* data, size_t size);
  // Writes the open chunk and flushes the file (called by write() when a chunk is full or old).
  void flush();
  void close();

  [[nodiscard]] uint64_t messages() const { return message_count_; }
  [[nodiscard]] uint32_t chunks() const { return chunk_count_; }
  [[nodiscard]] uint64_t bytesWritten() const { return offset_; }

 private:
  void put(const std::string& bytes);
  void finish();  // close()'s work: the last chunk, Data End, the summary, the footer

  WriterOptions opt_;
  std::FILE* f_ = nullptr;
  uint64_t offset_ = 0;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::vector<uint32_t> sequence_;       // per channel
  std::vector<uint64_t> channel_count_;  // messages per channel
  // the open chunk
  std::string chunk_;
  uint64_t chunk_start_ = 0, chunk_end_ = 0;
  bool chunk_open_ = false;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index_;  // channel -> (log time, offset)
  std::string chunk_indexes_;                                                   // Chunk Index records for the summary
  uint64_t message_count_ = 0, start_ = UINT64_MAX, end_ = 0;
  uint32_t chunk_count_ = 0;
  uint32_t data_crc_ = 0;  // of every byte before Data End
  bool data_ended_ = false;
  bool closed_ = false;
};

struct File {
  std::string profile, library;
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  std::vector<Message> messages;  // in file order
  bool summary = false;           // the file was closed (a Footer with a summary)
  uint64_t chunks = 0;
};

// Reads a whole file; throws Error naming the offset and the fault. A file
// whose end is missing (a recording cut short) is read up to the last whole
// record when allow_truncated, with File::summary false.
File read(const std::string& path, bool allow_truncated = true);
File parse(const std::string& bytes, bool allow_truncated = true);

}  // namespace helimap::mcap

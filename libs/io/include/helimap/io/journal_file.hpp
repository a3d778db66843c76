// The journal's file (core/journal.hpp has the format): appended, fsynced on
// demand, emptied by an atomic replacement, recovered at start.
#pragma once

#include "helimap/core/journal.hpp"

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace helimap::io {

class JournalFile {
 public:
  explicit JournalFile(std::string path) : path_(std::move(path)) {}
  ~JournalFile();
  JournalFile(const JournalFile&) = delete;
  JournalFile& operator=(const JournalFile&) = delete;

  struct Recovered {
    bool existed = false;
    bool foreign = false;  // the file is not a journal: moved aside (quarantined_to), nothing replayed
    std::string quarantined_to;
    uint64_t generation = 0;
    std::vector<std::vector<uint8_t>> records;  // the good records' payloads, in order
    size_t torn_bytes = 0;                      // a torn or corrupt tail, cut off
    std::string tail_error;
    std::string write_error;  // the records were read but the file cannot take appends (left closed)
  };
  // Reads what the file holds and cuts off a torn tail, so appends follow the
  // last good record. Throws std::runtime_error when the file cannot be read
  // (then nothing may replace it: the caller must not reset() it).
  Recovered recover();
  // Replaces the file by an empty journal of this generation (atomically:
  // the old one stays whole until the new one is in place) and opens it for
  // appends. Throws std::runtime_error naming the step and errno.
  void reset(uint64_t generation);
  // Appends one record (not yet durable). Throws std::runtime_error; a
  // record half written is cut off again, so the journal stays readable.
  void append(std::span<const uint8_t> payload);
  // Everything appended is on disk (fdatasync). Throws std::runtime_error.
  void sync();
  [[nodiscard]] bool open() const { return fd_ >= 0; }
  [[nodiscard]] uint64_t generation() const { return generation_; }
  [[nodiscard]] uint64_t bytes() const { return size_; }
  [[nodiscard]] uint64_t records() const { return records_; }
  [[nodiscard]] bool pending() const { return unsynced_; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  void close();
  std::string path_;
  int fd_ = -1;
  uint64_t generation_ = 0, size_ = 0, records_ = 0;
  bool unsynced_ = false;
};

}  // namespace helimap::io

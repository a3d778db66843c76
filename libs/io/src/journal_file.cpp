#include "helimap/io/journal_file.hpp"

#include "helimap/io/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace helimap::io {

namespace {
[[noreturn]] void fail(const std::string& what, const std::string& path, int err) {
  throw std::runtime_error(what + " '" + path + "': " + std::strerror(err));
}
}  // namespace

JournalFile::~JournalFile() {
  close();
}

void JournalFile::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

JournalFile::Recovered JournalFile::recover() {
  Recovered r;
  close();
  const auto bytes = readFile(path_, size_t(1) << 34);
  if (!bytes) return r;
  r.existed = true;
  const auto scan = core::scanJournal(*bytes);
  if (!scan.valid_header) {
    if (bytes->empty()) return r;  // a crash before the header was written: nothing was in it
    r.foreign = true;
    r.quarantined_to = quarantine(path_);
    return r;
  }
  r.generation = scan.generation;
  r.torn_bytes = scan.torn_bytes;
  r.tail_error = scan.tail_error;
  r.records.reserve(scan.records.size());
  for (const auto& [off, len] : scan.records)
    r.records.emplace_back(bytes->begin() + static_cast<std::ptrdiff_t>(off),
                           bytes->begin() + static_cast<std::ptrdiff_t>(off + len));
  // the records are returned whatever happens next: a journal that cannot be opened for writing
  // (a read-only disk) is still replayed; it then stays closed until a reset() can replace it
  generation_ = scan.generation;
  const int fd = ::open(path_.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) {
    r.write_error = std::string("cannot open for appends: ") + std::strerror(errno);
    return r;
  }
  if ((scan.torn_bytes > 0 && (::ftruncate(fd, static_cast<off_t>(scan.good_end)) != 0 || ::fsync(fd) != 0)) ||
      ::lseek(fd, static_cast<off_t>(scan.good_end), SEEK_SET) < 0) {
    r.write_error = std::string("cannot cut the torn tail: ") + std::strerror(errno);
    ::close(fd);
    return r;
  }
  fd_ = fd;
  size_ = scan.good_end;
  records_ = scan.records.size();
  unsynced_ = false;
  return r;
}

void JournalFile::reset(uint64_t generation) {
  close();
  atomicWriteFile(path_, core::encodeJournalHeader(generation));
  const int fd = ::open(path_.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail("cannot open", path_, errno);
  if (::lseek(fd, static_cast<off_t>(core::kJournalHeaderBytes), SEEK_SET) < 0) {
    const int e = errno;
    ::close(fd);
    fail("cannot seek in", path_, e);
  }
  fd_ = fd;
  generation_ = generation;
  size_ = core::kJournalHeaderBytes;
  records_ = 0;
  unsynced_ = false;
}

void JournalFile::append(std::span<const uint8_t> payload) {
  if (fd_ < 0) throw std::runtime_error("journal '" + path_ + "' is not open");
  const auto rec = core::encodeJournalRecord(payload);
  size_t off = 0;
  while (off < rec.size()) {
    const ssize_t n = ::write(fd_, rec.data() + off, rec.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int e = n < 0 ? errno : ENOSPC;
      // cut the half-written record off again: later records must follow a whole one
      if (::ftruncate(fd_, static_cast<off_t>(size_)) != 0 || ::lseek(fd_, static_cast<off_t>(size_), SEEK_SET) < 0)
        close();  // cannot even do that: the next reset() starts a fresh file
      fail("cannot append to", path_, e);
    }
    off += static_cast<size_t>(n);
  }
  size_ += rec.size();
  ++records_;
  unsynced_ = true;
}

void JournalFile::sync() {
  if (!unsynced_) return;
  if (fd_ < 0) throw std::runtime_error("journal '" + path_ + "' is not open");
  if (::fdatasync(fd_) != 0) {
    // after a failed fsync the kernel may have dropped the pages: nothing appended since the last
    // good sync can be trusted, so the journal stays closed until the next reset() (a save)
    const int e = errno;
    close();
    fail("cannot fsync", path_, e);
  }
  unsynced_ = false;
}

}  // namespace helimap::io

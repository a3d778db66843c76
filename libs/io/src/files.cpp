#include "helimap/io/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <stdexcept>

namespace helimap::io {
namespace {
[[noreturn]] void fail(const std::string& what, const std::string& path) {
  throw std::runtime_error(what + " '" + path + "': " + std::strerror(errno));
}
}  // namespace

namespace {
// Writes all of bytes to fd (retrying on EINTR); false with errno set on an error.
bool writeAll(int fd, std::span<const uint8_t> bytes) {
  size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + off, bytes.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    off += static_cast<size_t>(n);
  }
  return true;
}

// A path that names no file (a device such as /dev/null or /dev/stdout, a FIFO): written straight into.
// Replacing it by a temporary file renamed over it would put a regular file in the device's place
// (as root, /dev/null itself).
void writeInto(const std::string& path, std::span<const uint8_t> bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) fail("cannot open", path);
  if (!writeAll(fd, bytes)) {
    const int e = errno;
    ::close(fd);
    errno = e;
    fail("cannot write", path);
  }
  ::close(fd);
}
}  // namespace

void atomicWriteFile(const std::string& path, std::span<const uint8_t> bytes) {
  namespace fs = std::filesystem;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) {
      errno = EISDIR;
      fail("cannot write", path);
    }
    if (!S_ISREG(st.st_mode)) return writeInto(path, bytes);
  }
  const fs::path p(path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(dir, ec);
  const std::string tmp = (dir / ("." + p.filename().string() + ".tmp." + std::to_string(::getpid()))).string();
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail("cannot create", tmp);
  if (!writeAll(fd, bytes)) {
    const int e = errno;
    ::close(fd);
    ::unlink(tmp.c_str());
    errno = e;
    fail("cannot write", tmp);
  }
  if (::fsync(fd) != 0) {
    ::close(fd);
    ::unlink(tmp.c_str());
    fail("cannot fsync", tmp);
  }
  ::close(fd);
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    ::unlink(tmp.c_str());
    fail("cannot rename onto", path);
  }
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

void atomicWriteFile(const std::string& path, const std::string& text) {
  atomicWriteFile(path, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(text.data()), text.size()));
}

std::optional<std::vector<uint8_t>> readFile(const std::string& path, size_t max_bytes) {
  // O_NONBLOCK: a FIFO in a file's place must not block the open (it is refused below)
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) {
    if (errno == ENOENT) return std::nullopt;
    fail("cannot open", path);
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    fail("cannot stat", path);
  }
  if (!S_ISREG(st.st_mode)) {
    ::close(fd);
    throw std::runtime_error("'" + path + "' is " + (S_ISDIR(st.st_mode) ? "a directory" : "not a regular file") +
                             ", not a file");
  }
  if (static_cast<size_t>(st.st_size) > max_bytes) {
    ::close(fd);
    throw std::runtime_error("file '" + path + "' is larger than " + std::to_string(max_bytes) + " bytes");
  }
  std::vector<uint8_t> b(static_cast<size_t>(st.st_size));
  size_t off = 0;
  while (off < b.size()) {
    const ssize_t n = ::read(fd, b.data() + off, b.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      ::close(fd);
      fail("cannot read", path);
    }
    off += static_cast<size_t>(n);
  }
  ::close(fd);
  return b;
}

std::string quarantine(const std::string& path) {
  const std::string to = path + ".corrupt-" + std::to_string(std::time(nullptr));
  ::rename(path.c_str(), to.c_str());
  return to;
}

}  // namespace helimap::io

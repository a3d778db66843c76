// Durable files: nothing written is lost by a crash.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace helimap::io {

// Writes atomically: a temporary file in the same directory, fsync, rename
// over `path`, fsync of the directory. Throws std::runtime_error naming the
// step and errno. Creates missing parent directories.
void atomicWriteFile(const std::string& path, std::span<const uint8_t> bytes);
void atomicWriteFile(const std::string& path, const std::string& text);
// Reads a whole file of at most max_bytes; nullopt when it does not exist.
// Throws std::runtime_error when it cannot be read or is larger.
std::optional<std::vector<uint8_t>> readFile(const std::string& path, size_t max_bytes = size_t(1) << 31);
// Moves a bad file aside (path + ".corrupt-<unix time>") and returns the new name.
std::string quarantine(const std::string& path);

}  // namespace helimap::io

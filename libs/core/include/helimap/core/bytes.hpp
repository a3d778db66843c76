// Little-endian byte writing and bounded reading for the file codecs
// (map_codec, shared_map_codec, window_frame). A read past the end throws
// MapFormatError naming the format, so a truncated file is never half-read.
#pragma once

#include "helimap/core/map_codec.hpp"

#include <cstdint>
#include <cstring>
#include <span>
#include <string>
#include <vector>

namespace helimap::core::bytes {

template <class T>
void put(std::vector<uint8_t>& b, T v) {
  uint8_t t[sizeof(T)];
  std::memcpy(t, &v, sizeof(T));
  b.insert(b.end(), t, t + sizeof(T));
}

// Reads a T at pos and advances it; `what` names the format in the error.
template <class T>
T get(std::span<const uint8_t> b, size_t& pos, const char* what) {
  if (b.size() - pos < sizeof(T)) throw MapFormatError(std::string(what) + " truncated");
  T v;
  std::memcpy(&v, b.data() + pos, sizeof(T));
  pos += sizeof(T);
  return v;
}

}  // namespace helimap::core::bytes

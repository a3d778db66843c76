#include "helimap/link/leaf_pack.hpp"

#include <zstd.h>

#include <cstring>
#include <string>

namespace helimap::link {

namespace {
void putRecord(uint8_t* r, const core::DeltaLeaf& l) {
  float f[6];
  for (int i = 0; i < 3; ++i) {
    f[i] = static_cast<float>(l.box.lo[i]);
    f[3 + i] = static_cast<float>(l.box.hi[i]);
  }
  std::memcpy(r, f, 24);  // the host is little-endian (x86-64, aarch64): the wire order
  std::memcpy(r + 24, &l.value, 4);
}
core::DeltaLeaf getRecord(const uint8_t* r) {
  float f[6];
  int32_t v;
  std::memcpy(f, r, 24);
  std::memcpy(&v, r + 24, 4);
  return {core::Box{core::Vec3(f[0], f[1], f[2]), core::Vec3(f[3], f[4], f[5])}, v};
}
}  // namespace

std::vector<uint8_t> packLeaves(std::span<const core::DeltaLeaf> leaves, int level) {
  const size_t n = leaves.size();
  std::vector<uint8_t> raw(n * kRecordBytes), shuffled(n * kRecordBytes);
  for (size_t i = 0; i < n; ++i) putRecord(raw.data() + i * kRecordBytes, leaves[i]);
  for (size_t i = 0; i < n; ++i)
    for (size_t b = 0; b < kRecordBytes; ++b) shuffled[b * n + i] = raw[i * kRecordBytes + b];
  std::vector<uint8_t> out(ZSTD_compressBound(shuffled.size()));
  const size_t z = ZSTD_compress(out.data(), out.size(), shuffled.data(), shuffled.size(), level);
  if (ZSTD_isError(z)) throw PackError(std::string("zstd: ") + ZSTD_getErrorName(z));
  out.resize(z);
  return out;
}

std::vector<core::DeltaLeaf> unpackLeaves(std::span<const uint8_t> packed, uint32_t count) {
  if (count > kMaxPackedLeaves)
    throw PackError("packed leaves: " + std::to_string(count) + " leaves, more than " +
                    std::to_string(kMaxPackedLeaves));
  const unsigned long long size = ZSTD_getFrameContentSize(packed.data(), packed.size());
  if (size == ZSTD_CONTENTSIZE_ERROR) throw PackError("packed leaves: not a zstd frame");
  if (size == ZSTD_CONTENTSIZE_UNKNOWN) throw PackError("packed leaves: the zstd frame has no content size");
  if (size != static_cast<unsigned long long>(count) * kRecordBytes)
    throw PackError("packed leaves: " + std::to_string(size) + " bytes for " + std::to_string(count) +
                    " leaves (expected " + std::to_string(count * kRecordBytes) + ")");
  std::vector<uint8_t> shuffled(size);
  const size_t d = ZSTD_decompress(shuffled.data(), shuffled.size(), packed.data(), packed.size());
  if (ZSTD_isError(d)) throw PackError(std::string("packed leaves: zstd: ") + ZSTD_getErrorName(d));
  if (d != size) throw PackError("packed leaves: the frame decompressed short");
  const size_t n = count;
  std::vector<uint8_t> rec(kRecordBytes);
  std::vector<core::DeltaLeaf> out;
  out.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    for (size_t b = 0; b < kRecordBytes; ++b) rec[b] = shuffled[b * n + i];
    out.push_back(getRecord(rec.data()));
  }
  return out;
}

}  // namespace helimap::link

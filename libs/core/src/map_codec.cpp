#include "helimap/core/map_codec.hpp"

#include <array>
#include <cstring>

namespace helimap::core {
namespace {
constexpr char kMagic[8] = {'H', 'E', 'L', 'I', 'M', 'A', 'P', 'K'};

std::array<uint32_t, 256> makeCrcTable() {
  std::array<uint32_t, 256> t{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}

struct Writer {
  std::vector<uint8_t> b;
  template <class T>
  void put(T v) {
    uint8_t tmp[sizeof(T)];
    std::memcpy(tmp, &v, sizeof(T));
    b.insert(b.end(), tmp, tmp + sizeof(T));
  }
  void vec(const Vec3& v) {
    for (int i = 0; i < 3; ++i) put<double>(v[i]);
  }
};

struct Reader {
  std::span<const uint8_t> b;
  size_t pos = 0;
  template <class T>
  T get(const char* what) {
    if (b.size() - pos < sizeof(T)) throw MapFormatError(std::string("map file truncated in ") + what);
    T v;
    std::memcpy(&v, b.data() + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  Vec3 vec(const char* what) {
    Vec3 v;
    for (int i = 0; i < 3; ++i) v[i] = get<double>(what);
    return v;
  }
};
}  // namespace

uint32_t crc32(std::span<const uint8_t> data, uint32_t crc) {
  static const auto table = makeCrcTable();
  crc = ~crc;
  for (uint8_t x : data) crc = table[(crc ^ x) & 0xff] ^ (crc >> 8);
  return ~crc;
}

std::vector<uint8_t> encodeMap(const KdTree& tree, const std::string& metadata) {
  const KdTree::Snapshot s = tree.snapshot();
  Writer h;
  h.vec(s.root_box.lo);
  h.vec(s.root_box.hi);
  h.vec(s.options.initial_box.lo);
  h.vec(s.options.initial_box.hi);
  h.put<double>(s.options.min_cell_size_m);
  h.put<int32_t>(s.options.merge_tolerance);
  h.put<int32_t>(s.options.init_value);
  h.put<uint8_t>(static_cast<uint8_t>(s.options.add_mode));
  h.put<uint8_t>(static_cast<uint8_t>(s.options.parent_value));
  h.put<uint8_t>(static_cast<uint8_t>(s.options.split_policy));
  h.put<double>(s.options.flat_z_weight);
  h.put<uint8_t>(static_cast<uint8_t>((s.options.grow ? 1 : 0) | (s.options.merge_across_sign ? 2 : 0) |
                                      (s.options.cover_test == CoverTest::kThesisX1 ? 4 : 0) |
                                      (s.options.split_children == SplitChildren::kInitValue ? 8 : 0) |
                                      (s.options.outside == OutsideBoxes::kMarkBorder ? 16 : 0)));
  h.put<uint32_t>(s.grow_steps);
  h.put<uint32_t>(s.version);
  h.put<uint32_t>(static_cast<uint32_t>(metadata.size()));
  h.b.insert(h.b.end(), metadata.begin(), metadata.end());

  Writer w;
  w.b.insert(w.b.end(), kMagic, kMagic + 8);
  const bool thesis_modes = s.options.cover_test != CoverTest::kAllAxes ||
                            s.options.split_children != SplitChildren::kInherit ||
                            s.options.outside != OutsideBoxes::kReject;
  w.put<uint32_t>(thesis_modes ? 2 : 1);
  w.put<uint32_t>(static_cast<uint32_t>(h.b.size()));
  w.b.insert(w.b.end(), h.b.begin(), h.b.end());
  w.put<uint64_t>(s.preorder.size());
  w.b.reserve(w.b.size() + s.preorder.size() * 5 + 4);
  for (const auto& [axis, value] : s.preorder) {
    w.put<uint8_t>(axis);
    w.put<int32_t>(value);
  }
  w.put<uint32_t>(crc32(w.b));
  return std::move(w.b);
}

DecodedMap decodeMap(std::span<const uint8_t> bytes) {
  if (bytes.size() < 8 + 4 + 4 + 8 + 4)
    throw MapFormatError("map file truncated: " + std::to_string(bytes.size()) + " bytes");
  if (std::memcmp(bytes.data(), kMagic, 8) != 0) throw MapFormatError("not a helimap map file (bad magic)");
  Reader r{bytes, 8};
  const auto version = r.get<uint32_t>("version");
  if (version > kMapFormatVersion)
    throw MapFormatError("map file format version " + std::to_string(version) + " is newer than this build reads (" +
                         std::to_string(kMapFormatVersion) + ")");
  if (version == 0) throw MapFormatError("map file format version 0 is invalid");
  const uint32_t stored_crc = [&] {
    uint32_t c;
    std::memcpy(&c, bytes.data() + bytes.size() - 4, 4);
    return c;
  }();
  if (crc32(bytes.first(bytes.size() - 4)) != stored_crc)
    throw MapFormatError("map file checksum mismatch (corrupt or truncated)");
  const auto hlen = r.get<uint32_t>("header length");
  if (hlen > bytes.size() - r.pos) throw MapFormatError("map file header length exceeds the file");
  KdTree::Snapshot s;
  s.root_box.lo = r.vec("header");
  s.root_box.hi = r.vec("header");
  s.options.initial_box.lo = r.vec("header");
  s.options.initial_box.hi = r.vec("header");
  s.options.min_cell_size_m = r.get<double>("header");
  s.options.merge_tolerance = r.get<int32_t>("header");
  s.options.init_value = r.get<int32_t>("header");
  const auto am = r.get<uint8_t>("header"), pv = r.get<uint8_t>("header"), sp = r.get<uint8_t>("header");
  if (am > 1 || pv > 1 || sp > 1) throw MapFormatError("map file header holds an unknown mode");
  s.options.add_mode = static_cast<AddMode>(am);
  s.options.parent_value = static_cast<ParentValue>(pv);
  s.options.split_policy = static_cast<SplitPolicy>(sp);
  s.options.flat_z_weight = r.get<double>("header");
  const auto flags = r.get<uint8_t>("header");
  s.options.grow = (flags & 1) != 0;
  if ((flags & ~(version >= 2 ? 0x1f : 0x03)) != 0)
    throw MapFormatError("map file header holds unknown option flags (format version " + std::to_string(version) + ")");
  s.options.merge_across_sign = (flags & 2) != 0;
  s.options.cover_test = (flags & 4) != 0 ? CoverTest::kThesisX1 : CoverTest::kAllAxes;
  s.options.split_children = (flags & 8) != 0 ? SplitChildren::kInitValue : SplitChildren::kInherit;
  s.options.outside = (flags & 16) != 0 ? OutsideBoxes::kMarkBorder : OutsideBoxes::kReject;
  s.grow_steps = r.get<uint32_t>("header");
  s.version = r.get<uint32_t>("header");
  const auto mlen = r.get<uint32_t>("metadata length");
  if (mlen > bytes.size() - r.pos) throw MapFormatError("map file metadata length exceeds the file");
  std::string meta(reinterpret_cast<const char*>(bytes.data() + r.pos), mlen);
  r.pos += mlen;
  const auto count = r.get<uint64_t>("node count");
  if (count == 0 || count > (bytes.size() - r.pos) / 5)
    throw MapFormatError("map file node count " + std::to_string(count) + " does not fit the file");
  s.preorder.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    const auto axis = r.get<uint8_t>("nodes");
    const auto value = r.get<int32_t>("nodes");
    s.preorder.emplace_back(axis, value);
  }
  if (r.pos + 4 != bytes.size()) throw MapFormatError("map file has trailing bytes");
  try {
    return DecodedMap{KdTree::fromSnapshot(s), std::move(meta)};
  } catch (const std::invalid_argument& e) {
    throw MapFormatError(std::string("map file structure invalid: ") + e.what());
  }
}

}  // namespace helimap::core

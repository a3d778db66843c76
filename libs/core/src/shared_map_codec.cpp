#include "helimap/core/shared_map_codec.hpp"

#include "helimap/core/bytes.hpp"
#include "helimap/core/map_codec.hpp"

#include <cstring>

namespace helimap::core {

namespace {
using bytes::put;
template <class T>
T get(std::span<const uint8_t> b, size_t& pos) {
  return bytes::get<T>(b, pos, "shared map file");
}
constexpr char kMagic[8] = {'H', 'E', 'L', 'I', 'M', 'A', 'P', 'S'};
}  // namespace

std::vector<uint8_t> encodeShared(const SharedMap& m, uint64_t next_token) {
  std::vector<uint8_t> b(kMagic, kMagic + 8);
  put<uint32_t>(b, 2);  // 2: a baseline per vehicle (MergeRule::kForgetContradicted)
  put<uint64_t>(b, next_token);
  const auto shared = encodeMap(m.shared());
  put<uint64_t>(b, shared.size());
  b.insert(b.end(), shared.begin(), shared.end());
  put<uint32_t>(b, static_cast<uint32_t>(m.mirrors().size()));
  for (const auto& [v, t] : m.mirrors()) {
    const auto& c = m.contributions().at(v);
    put<uint32_t>(b, v);
    put<uint64_t>(b, c.version);
    put<uint64_t>(b, c.deltas);
    put<uint64_t>(b, c.leaves);
    const auto e = encodeMap(t);
    put<uint64_t>(b, e.size());
    b.insert(b.end(), e.begin(), e.end());
    const auto base = m.baselines().find(v);
    b.push_back(base == m.baselines().end() ? 0 : 1);
    if (base != m.baselines().end()) {
      const auto eb = encodeMap(base->second);
      put<uint64_t>(b, eb.size());
      b.insert(b.end(), eb.begin(), eb.end());
    }
  }
  put<uint32_t>(b, crc32(b));
  return b;
}

DecodedShared decodeShared(std::span<const uint8_t> bytes, const KdTreeOptions& opt) {
  if (bytes.size() < 12 + 4 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    throw MapFormatError("not a helimap shared map file");
  uint32_t crc;
  std::memcpy(&crc, bytes.data() + bytes.size() - 4, 4);
  if (crc32(bytes.first(bytes.size() - 4)) != crc) throw MapFormatError("shared map file checksum mismatch");
  const auto body = bytes.first(bytes.size() - 4);
  size_t pos = 8;
  const auto ver = get<uint32_t>(body, pos);
  if (ver != 1 && ver != 2) throw MapFormatError("shared map file version " + std::to_string(ver) + " not supported");
  const auto token = get<uint64_t>(body, pos);
  const auto slen = get<uint64_t>(body, pos);
  if (slen > body.size() - pos) throw MapFormatError("shared map file truncated");
  auto shared = decodeMap(body.subspan(pos, slen));
  pos += slen;
  SharedMap m(opt, opt);
  m.sharedMutable() = std::move(shared.tree);
  const auto n = get<uint32_t>(body, pos);
  if (n > 100000) throw MapFormatError("shared map file: implausible vehicle count");
  for (uint32_t i = 0; i < n; ++i) {
    const auto v = get<uint32_t>(body, pos);
    SharedMap::Contribution c;
    c.version = get<uint64_t>(body, pos);
    c.deltas = get<uint64_t>(body, pos);
    c.leaves = get<uint64_t>(body, pos);
    const auto len = get<uint64_t>(body, pos);
    if (len > body.size() - pos) throw MapFormatError("shared map file truncated");
    auto t = decodeMap(body.subspan(pos, len));
    pos += len;
    std::optional<KdTree> base;
    if (ver >= 2) {
      if (pos >= body.size()) throw MapFormatError("shared map file truncated");
      const uint8_t has = body[pos++];
      if (has > 1) throw MapFormatError("shared map file: bad baseline flag");
      if (has) {
        const auto blen = get<uint64_t>(body, pos);
        if (blen > body.size() - pos) throw MapFormatError("shared map file truncated");
        base = decodeMap(body.subspan(pos, blen)).tree;
        pos += blen;
      }
    }
    m.restore(v, std::move(t.tree), c.version, c, std::move(base));
  }
  if (pos != body.size()) throw MapFormatError("shared map file has trailing bytes");
  return {std::move(m), token};
}

}  // namespace helimap::core

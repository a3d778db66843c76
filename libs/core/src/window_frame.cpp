#include "helimap/core/window_frame.hpp"

#include "helimap/core/bytes.hpp"
#include "helimap/core/map_codec.hpp"

#include <cmath>
#include <cstring>

namespace helimap::core {

namespace {
using bytes::put;
template <class T>
T get(std::span<const uint8_t> b, size_t& pos) {
  return bytes::get<T>(b, pos, "window frame");
}
constexpr char kMagic[8] = {'H', 'E', 'L', 'I', 'M', 'A', 'P', 'W'};
constexpr size_t kMaxCells = size_t(1) << 28;

}  // namespace

WindowFrame captureWindow(const LocalMap& map, uint32_t vehicle_id, int64_t stamp_ns) {
  WindowFrame f;
  f.vehicle_id = vehicle_id;
  f.stamp_ns = stamp_ns;
  f.origin = map.origin();
  f.cell_size_m = map.options().cell_size_m;
  f.dims = map.options().dims;
  f.sensor_offset = map.sensorOffset();
  f.cells.resize(static_cast<size_t>(f.dims[0]) * f.dims[1] * f.dims[2]);
  size_t i = 0;
  for (int x = 0; x < f.dims[0]; ++x)
    for (int y = 0; y < f.dims[1]; ++y)
      for (int z = 0; z < f.dims[2]; ++z) f.cells[i++] = map.at({x, y, z});
  return f;
}

std::vector<uint8_t> encodeWindowFrame(const WindowFrame& f) {
  std::vector<uint8_t> b(kMagic, kMagic + 8);
  b.reserve(96 + f.cells.size() * 4);
  put<uint32_t>(b, 1);
  put<uint32_t>(b, f.vehicle_id);
  put<int64_t>(b, f.stamp_ns);
  for (int i = 0; i < 3; ++i) put<double>(b, f.origin[i]);
  put<double>(b, f.cell_size_m);
  for (int i = 0; i < 3; ++i) put<int32_t>(b, f.dims[i]);
  for (int i = 0; i < 3; ++i) put<double>(b, f.sensor_offset[i]);
  const size_t at = b.size();
  b.resize(at + f.cells.size() * 4);
  std::memcpy(b.data() + at, f.cells.data(), f.cells.size() * 4);
  put<uint32_t>(b, crc32(b));
  return b;
}

WindowFrame decodeWindowFrame(std::span<const uint8_t> bytes) {
  if (bytes.size() < 16 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    throw MapFormatError("not a helimap window frame");
  uint32_t crc;
  std::memcpy(&crc, bytes.data() + bytes.size() - 4, 4);
  const auto body = bytes.first(bytes.size() - 4);
  if (crc32(body) != crc) throw MapFormatError("window frame checksum mismatch");
  size_t pos = 8;
  const auto ver = get<uint32_t>(body, pos);
  if (ver != 1) throw MapFormatError("window frame version " + std::to_string(ver) + " not supported");
  WindowFrame f;
  f.vehicle_id = get<uint32_t>(body, pos);
  f.stamp_ns = get<int64_t>(body, pos);
  for (int i = 0; i < 3; ++i) f.origin[i] = get<double>(body, pos);
  f.cell_size_m = get<double>(body, pos);
  for (int i = 0; i < 3; ++i) f.dims[i] = get<int32_t>(body, pos);
  for (int i = 0; i < 3; ++i) f.sensor_offset[i] = get<double>(body, pos);
  if (!std::isfinite(f.cell_size_m) || f.cell_size_m <= 0 || !f.origin.allFinite() || !f.sensor_offset.allFinite())
    throw MapFormatError("window frame: non-finite or non-positive placement");
  size_t n = 1;
  for (int i = 0; i < 3; ++i) {
    if (f.dims[i] < 1 || f.dims[i] > 4096) throw MapFormatError("window frame: dimension out of range");
    n *= static_cast<size_t>(f.dims[i]);
  }
  if (n > kMaxCells || (body.size() - pos) != n * 4)
    throw MapFormatError("window frame: cell count does not match its size");
  f.cells.resize(n);
  std::memcpy(f.cells.data(), body.data() + pos, n * 4);
  return f;
}

}  // namespace helimap::core

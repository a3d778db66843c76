// A picture-ready copy of the local map's window at one moment (thesis
// Figures 8-5 to 8-11): its placement, the sensor's offset and every cell's
// value. The local mapper writes these as files (docs/formats.md, "Local
// window frames"); `helimap-mapctl report` turns them into pictures and an
// animation, so the flying process never links a picture library.
//
// Byte layout (little endian): magic "HELIMAPW" | u32 format version (1) |
// u32 vehicle id | i64 stamp ns | 3 f64 origin (NED m, the grid's min corner) |
// f64 cell size m | 3 i32 dims | 3 f64 sensor offset in the grid (m) |
// dims[0]*dims[1]*dims[2] i32 cell values, x slowest, z fastest |
// u32 CRC-32 of everything before it.
#pragma once

#include "helimap/core/local_map.hpp"

#include <cstdint>
#include <span>
#include <vector>

namespace helimap::core {

struct WindowFrame {
  uint32_t vehicle_id = 0;
  int64_t stamp_ns = 0;
  Vec3 origin = Vec3::Zero();
  double cell_size_m = 0;
  Idx3 dims{0, 0, 0};
  Vec3 sensor_offset = Vec3::Zero();
  std::vector<int32_t> cells;  // x slowest, z fastest

  [[nodiscard]] int32_t at(int x, int y, int z) const {
    return cells[(static_cast<size_t>(x) * dims[1] + y) * dims[2] + z];
  }
};

WindowFrame captureWindow(const LocalMap& map, uint32_t vehicle_id, int64_t stamp_ns);
std::vector<uint8_t> encodeWindowFrame(const WindowFrame& f);
// Throws MapFormatError naming what is wrong (magic, version, sizes, CRC).
WindowFrame decodeWindowFrame(std::span<const uint8_t> bytes);

}  // namespace helimap::core

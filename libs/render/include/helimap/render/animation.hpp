// Animated GIFs of pictures (giflib): the local window over time, the shared
// map growing. Each frame is quantized to its own 256-colour table; frames of
// other sizes are placed at the top left of the largest, on white.
#pragma once

#include "helimap/render/image.hpp"

#include <cstdint>
#include <string>
#include <vector>

namespace helimap::render {

struct GifOptions {
  double frame_s = 0.4;       // each frame's display time (GIF: in 1/100 s)
  double last_frame_s = 2.0;  // the last frame stays longer
  bool loop = true;           // NETSCAPE2.0 loop forever
};

// The GIF file's bytes. Throws std::invalid_argument for no frames,
// std::runtime_error where giflib fails (its message).
std::vector<uint8_t> encodeGif(const std::vector<Picture>& frames, const GifOptions& opt = {});
// Written atomically; throws std::runtime_error naming the file.
void writeGif(const std::string& path, const std::vector<Picture>& frames, const GifOptions& opt = {});

// A decoded GIF (to check what was written): the logical screen, and per
// frame its delay and RGB pixels (the whole screen, frames composed in order).
struct DecodedGif {
  int width = 0, height = 0;
  bool loops = false;
  std::vector<int> delays_cs;
  std::vector<std::vector<uint8_t>> frames_rgb;
};
DecodedGif decodeGif(const std::vector<uint8_t>& bytes);  // throws std::runtime_error

}  // namespace helimap::render

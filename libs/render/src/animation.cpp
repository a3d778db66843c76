#include "helimap/render/animation.hpp"

#include "canvas.hpp"

#include <gif_lib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>

namespace helimap::render {

namespace {
std::string gifError(int code) {
  const char* m = GifErrorString(code);
  return m ? m : ("giflib error " + std::to_string(code));
}

int toCs(double s) {
  return static_cast<int>(std::clamp(std::lround(s * 100.0), 1L, 65535L));
}

struct Sink {
  std::vector<uint8_t> bytes;
};
// (called from C: nothing may be thrown through it; a short write is giflib's error)
int writeTo(GifFileType* g, const GifByteType* data, int len) noexcept {
  try {
    auto* s = static_cast<Sink*>(g->UserData);
    s->bytes.insert(s->bytes.end(), data, data + len);
    return len;
  } catch (...) {
    return 0;
  }
}

struct Source {
  const std::vector<uint8_t>* bytes;
  size_t at = 0;
};
int readFrom(GifFileType* g, GifByteType* out, int len) noexcept {
  auto* s = static_cast<Source*>(g->UserData);
  const size_t n = std::min(static_cast<size_t>(std::max(0, len)), s->bytes->size() - s->at);
  std::memcpy(out, s->bytes->data() + s->at, n);
  s->at += n;
  return static_cast<int>(n);
}
struct EncoderClose {
  void operator()(GifFileType* g) const {
    int err = 0;
    EGifCloseFile(g, &err);
  }
};
struct DecoderClose {
  void operator()(GifFileType* g) const {
    int err = 0;
    DGifCloseFile(g, &err);
  }
};
}  // namespace

std::vector<uint8_t> encodeGif(const std::vector<Picture>& frames, const GifOptions& opt) {
  if (frames.empty()) throw std::invalid_argument("animation: no frames");
  int sw = 0, sh = 0;
  for (const auto& f : frames) sw = std::max(sw, f.width()), sh = std::max(sh, f.height());
  if (sw > 65535 || sh > 65535) throw std::invalid_argument("animation: frames larger than a GIF allows");
  Sink sink;
  int err = 0;
  std::unique_ptr<GifFileType, EncoderClose> owned(EGifOpen(&sink, writeTo, &err));  // closed on every way out
  if (!owned) throw std::runtime_error("giflib: " + gifError(err));
  GifFileType* g = owned.get();
  auto fail = [&](const std::string& what) { throw std::runtime_error("giflib: " + what + ": " + gifError(g->Error)); };
  EGifSetGifVersion(g, true);
  if (EGifPutScreenDesc(g, sw, sh, 8, 0, nullptr) == GIF_ERROR) fail("screen");
  if (opt.loop) {  // NETSCAPE2.0: loop forever
    const GifByteType app[] = {'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0'};
    const GifByteType sub[] = {1, 0, 0};
    if (EGifPutExtensionLeader(g, APPLICATION_EXT_FUNC_CODE) == GIF_ERROR ||
        EGifPutExtensionBlock(g, sizeof app, app) == GIF_ERROR ||
        EGifPutExtensionBlock(g, sizeof sub, sub) == GIF_ERROR || EGifPutExtensionTrailer(g) == GIF_ERROR)
      fail("loop extension");
  }
  std::vector<GifByteType> r, gr, b, idx;
  for (size_t k = 0; k < frames.size(); ++k) {
    // every frame covers the whole screen: smaller ones are padded with white
    const auto rgb = frames[k].rgb();
    const size_t n = static_cast<size_t>(sw) * static_cast<size_t>(sh);
    r.assign(n, 255), gr.assign(n, 255), b.assign(n, 255), idx.assign(n, 0);
    for (int y = 0; y < frames[k].height(); ++y)
      for (int x = 0; x < frames[k].width(); ++x) {
        const size_t s = (static_cast<size_t>(y) * static_cast<size_t>(frames[k].width()) + static_cast<size_t>(x)) * 3;
        const size_t d = static_cast<size_t>(y) * static_cast<size_t>(sw) + static_cast<size_t>(x);
        r[d] = rgb[s], gr[d] = rgb[s + 1], b[d] = rgb[s + 2];
      }
    GifColorType colours[256];
    int size = 256;
    if (GifQuantizeBuffer(static_cast<unsigned>(sw), static_cast<unsigned>(sh), &size, r.data(), gr.data(), b.data(),
                          idx.data(), colours) == GIF_ERROR)
      fail("quantizing frame " + std::to_string(k));
    // giflib's median cut works on 5 bits a channel (white comes out 248): each entry becomes the
    // mean of the pixels it stands for (one refinement step), so flat areas keep their exact colour
    std::array<std::array<uint64_t, 4>, 256> sum{};
    for (size_t i = 0; i < n; ++i) {
      auto& e = sum[idx[i]];
      e[0] += r[i], e[1] += gr[i], e[2] += b[i], ++e[3];
    }
    for (size_t c = 0; c < 256; ++c)
      if (sum[c][3] > 0) {
        const uint64_t m = sum[c][3];
        colours[c].Red = static_cast<GifByteType>((sum[c][0] + m / 2) / m);
        colours[c].Green = static_cast<GifByteType>((sum[c][1] + m / 2) / m);
        colours[c].Blue = static_cast<GifByteType>((sum[c][2] + m / 2) / m);
      }
    std::unique_ptr<ColorMapObject, void (*)(ColorMapObject*)> map(GifMakeMapObject(256, colours), GifFreeMapObject);
    if (!map) fail("colour map");
    GraphicsControlBlock gcb{};
    gcb.DisposalMode = DISPOSE_DO_NOT;
    gcb.DelayTime = toCs(k + 1 == frames.size() ? std::max(opt.frame_s, opt.last_frame_s) : opt.frame_s);
    gcb.TransparentColor = NO_TRANSPARENT_COLOR;
    GifByteType ext[4];
    EGifGCBToExtension(&gcb, ext);
    const bool ok = EGifPutExtension(g, GRAPHICS_EXT_FUNC_CODE, 4, ext) != GIF_ERROR &&
                    EGifPutImageDesc(g, 0, 0, sw, sh, false, map.get()) != GIF_ERROR;
    if (!ok) fail("frame " + std::to_string(k));
    for (int y = 0; y < sh; ++y)
      if (EGifPutLine(g, idx.data() + static_cast<size_t>(y) * static_cast<size_t>(sw), sw) == GIF_ERROR)
        fail("frame " + std::to_string(k) + " pixels");
  }
  if (EGifCloseFile(owned.release(), &err) == GIF_ERROR) throw std::runtime_error("giflib: closing: " + gifError(err));
  return std::move(sink.bytes);
}

void writeGif(const std::string& path, const std::vector<Picture>& frames, const GifOptions& opt) {
  detail::writeNamed(path, [&] { return encodeGif(frames, opt); });
}

DecodedGif decodeGif(const std::vector<uint8_t>& bytes) {
  Source src{&bytes};
  int err = 0;
  std::unique_ptr<GifFileType, DecoderClose> owned(DGifOpen(&src, readFrom, &err));
  if (!owned) throw std::runtime_error("giflib: " + gifError(err));
  GifFileType* g = owned.get();
  if (DGifSlurp(g) == GIF_ERROR) throw std::runtime_error("giflib: reading: " + gifError(g->Error));
  DecodedGif out;
  out.width = g->SWidth;
  out.height = g->SHeight;
  const size_t n = static_cast<size_t>(out.width) * static_cast<size_t>(out.height);
  std::vector<uint8_t> screen(n * 3, 255);
  for (int k = 0; k < g->ImageCount; ++k) {
    const SavedImage& im = g->SavedImages[k];
    for (int e = 0; e < im.ExtensionBlockCount; ++e)
      if (im.ExtensionBlocks[e].Function == APPLICATION_EXT_FUNC_CODE && im.ExtensionBlocks[e].ByteCount == 11 &&
          std::memcmp(im.ExtensionBlocks[e].Bytes, "NETSCAPE2.0", 11) == 0)
        out.loops = true;
    GraphicsControlBlock gcb{};
    out.delays_cs.push_back(DGifSavedExtensionToGCB(g, k, &gcb) == GIF_OK ? gcb.DelayTime : 0);
    const ColorMapObject* map = im.ImageDesc.ColorMap ? im.ImageDesc.ColorMap : g->SColorMap;
    const GifImageDesc& d = im.ImageDesc;
    for (int y = 0; y < d.Height; ++y)
      for (int x = 0; x < d.Width; ++x) {
        const int sx = d.Left + x, sy = d.Top + y;
        if (sx < 0 || sy < 0 || sx >= out.width || sy >= out.height || !map) continue;
        const int c = im.RasterBits[static_cast<size_t>(y) * static_cast<size_t>(d.Width) + static_cast<size_t>(x)];
        if (c >= map->ColorCount) continue;
        uint8_t* p = &screen[(static_cast<size_t>(sy) * static_cast<size_t>(out.width) + static_cast<size_t>(sx)) * 3];
        p[0] = map->Colors[c].Red, p[1] = map->Colors[c].Green, p[2] = map->Colors[c].Blue;
      }
    out.frames_rgb.push_back(screen);
  }
  return out;
}

}  // namespace helimap::render

// The drawing surface the pictures are made on: a cairo recording surface
// (replayed onto PNG, SVG or PDF when written), with the few primitives the
// pictures use. Text is laid out by pango in DejaVu Sans.
#pragma once

#include "helimap/render/image.hpp"

#include "helimap/io/files.hpp"

#include <cairo.h>

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace helimap::render {

struct Picture::Impl {
  int w = 0, h = 0;
  cairo_surface_t* rec = nullptr;  // owned
  Impl(int w_, int h_, cairo_surface_t* r) : w(w_), h(h_), rec(r) {}
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;
  ~Impl() { cairo_surface_destroy(rec); }
};

namespace detail {

enum class Align { kLeft, kCenter, kRight };

class Canvas {
 public:
  Canvas(int w, int h, Rgb background = {255, 255, 255});
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;
  ~Canvas();
  [[nodiscard]] cairo_t* cr() const { return cr_; }
  [[nodiscard]] int width() const { return w_; }
  [[nodiscard]] int height() const { return h_; }

  void source(Rgb c, double alpha = 1.0);
  void rect(double x0, double y0, double x1, double y1, Rgb c, double alpha = 1.0);  // filled
  void outline(double x0, double y0, double x1, double y1, Rgb c, double width = 1.0);
  void line(double x0, double y0, double x1, double y1, Rgb c, double width = 1.0);
  void polyline(const std::vector<std::pair<double, double>>& pts, Rgb c, double width = 1.0);
  void polygon(const std::vector<std::pair<double, double>>& pts, Rgb c);  // filled
  // Text with its top at y, anchored at x by `align`; rotated by angle_deg
  // (counter-clockwise) about the anchor. Returns its width in pixels.
  double text(double x, double y, const std::string& s, double px, Rgb c, Align align = Align::kLeft, bool bold = false,
              double angle_deg = 0);
  [[nodiscard]] std::pair<double, double> textSize(const std::string& s, double px, bool bold = false) const;
  // RGB pixels (w x h, row-major) drawn at (x, y), each pixel `scale` units, unsmoothed.
  void raster(double x, double y, int w, int h, const std::vector<Rgb>& px, double scale = 1.0);
  void picture(const Picture& p, double x, double y);
  // A vertical bar of the colour ramp, 0 at the bottom.
  void rampBar(double x0, double y0, double x1, double y1);

  Picture finish();

 private:
  int w_, h_;
  cairo_surface_t* rec_ = nullptr;
  cairo_t* cr_ = nullptr;
};

// `encode()` the file's bytes, written atomically to `path`; every error names the file.
template <class Encode>
void writeNamed(const std::string& path, Encode encode) {
  decltype(encode()) bytes;
  try {
    bytes = encode();
  } catch (const std::exception& e) {
    throw std::runtime_error("'" + path + "': " + e.what());
  }
  try {
    io::atomicWriteFile(path, bytes);
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot write '" + path + "': " + e.what());
  }
}

}  // namespace detail
}  // namespace helimap::render

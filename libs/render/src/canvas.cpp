#include "canvas.hpp"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <pango/pangocairo.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace helimap::render {

namespace detail {

namespace {
// Pango wants UTF-8; a title from the command line may not be.
std::string validUtf8(const std::string& s) {
  if (g_utf8_validate(s.data(), static_cast<gssize>(s.size()), nullptr)) return s;
  std::string out = s;
  for (char& c : out)
    if (static_cast<unsigned char>(c) >= 0x80) c = '?';
  return out;
}

PangoLayout* layoutFor(cairo_t* cr, const std::string& s, double px, bool bold) {
  PangoLayout* layout = pango_cairo_create_layout(cr);
  PangoFontDescription* fd = pango_font_description_from_string("DejaVu Sans");
  pango_font_description_set_absolute_size(fd, px * PANGO_SCALE);
  if (bold) pango_font_description_set_weight(fd, PANGO_WEIGHT_BOLD);
  pango_layout_set_font_description(layout, fd);
  pango_font_description_free(fd);
  const std::string t = validUtf8(s);
  pango_layout_set_text(layout, t.data(), static_cast<int>(t.size()));
  return layout;
}
}  // namespace

Canvas::Canvas(int w, int h, Rgb background) : w_(w), h_(h) {
  if (w <= 0 || h <= 0 || w > 32767 || h > 32767)
    throw std::invalid_argument("picture size " + std::to_string(w) + "x" + std::to_string(h) + " is out of range");
  const cairo_rectangle_t extents{0, 0, static_cast<double>(w), static_cast<double>(h)};
  rec_ = cairo_recording_surface_create(CAIRO_CONTENT_COLOR_ALPHA, &extents);
  cr_ = cairo_create(rec_);
  source(background);
  cairo_paint(cr_);
  cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
  cairo_set_line_cap(cr_, CAIRO_LINE_CAP_ROUND);
}

Canvas::~Canvas() {
  if (cr_) cairo_destroy(cr_);
  if (rec_) cairo_surface_destroy(rec_);
}

void Canvas::source(Rgb c, double alpha) {
  cairo_set_source_rgba(cr_, c.r / 255.0, c.g / 255.0, c.b / 255.0, alpha);
}

void Canvas::rect(double x0, double y0, double x1, double y1, Rgb c, double alpha) {
  source(c, alpha);
  cairo_rectangle(cr_, x0, y0, x1 - x0, y1 - y0);
  cairo_fill(cr_);
}

void Canvas::outline(double x0, double y0, double x1, double y1, Rgb c, double width) {
  source(c);
  cairo_set_line_width(cr_, width);
  cairo_rectangle(cr_, x0, y0, x1 - x0, y1 - y0);
  cairo_stroke(cr_);
}

void Canvas::line(double x0, double y0, double x1, double y1, Rgb c, double width) {
  polyline({{x0, y0}, {x1, y1}}, c, width);
}

void Canvas::polyline(const std::vector<std::pair<double, double>>& pts, Rgb c, double width) {
  if (pts.size() < 2) return;
  source(c);
  cairo_set_line_width(cr_, width);
  cairo_move_to(cr_, pts[0].first, pts[0].second);
  for (size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr_, pts[i].first, pts[i].second);
  cairo_stroke(cr_);
}

void Canvas::polygon(const std::vector<std::pair<double, double>>& pts, Rgb c) {
  if (pts.size() < 3) return;
  source(c);
  cairo_move_to(cr_, pts[0].first, pts[0].second);
  for (size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr_, pts[i].first, pts[i].second);
  cairo_close_path(cr_);
  cairo_fill(cr_);
}

std::pair<double, double> Canvas::textSize(const std::string& s, double px, bool bold) const {
  PangoLayout* layout = layoutFor(cr_, s, px, bold);
  int tw = 0, th = 0;
  pango_layout_get_pixel_size(layout, &tw, &th);
  g_object_unref(layout);
  return {tw, th};
}

double Canvas::text(double x, double y, const std::string& s, double px, Rgb c, Align align, bool bold,
                    double angle_deg) {
  if (s.empty()) return 0;
  PangoLayout* layout = layoutFor(cr_, s, px, bold);
  int tw = 0, th = 0;
  pango_layout_get_pixel_size(layout, &tw, &th);
  cairo_save(cr_);
  cairo_translate(cr_, x, y);
  if (angle_deg != 0) cairo_rotate(cr_, -angle_deg * 3.14159265358979323846 / 180.0);
  const double dx = align == Align::kLeft ? 0 : align == Align::kCenter ? -tw / 2.0 : -tw;
  cairo_move_to(cr_, dx, 0);
  source(c);
  pango_cairo_show_layout(cr_, layout);
  cairo_restore(cr_);
  g_object_unref(layout);
  return tw;
}

void Canvas::raster(double x, double y, int w, int h, const std::vector<Rgb>& px, double scale) {
  if (w <= 0 || h <= 0) return;
  if (px.size() != static_cast<size_t>(w) * static_cast<size_t>(h))
    throw std::invalid_argument("raster: pixel count does not match its size");
  cairo_surface_t* img = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
  if (cairo_surface_status(img) != CAIRO_STATUS_SUCCESS) {
    cairo_surface_destroy(img);
    throw std::runtime_error("raster: cairo cannot make a " + std::to_string(w) + "x" + std::to_string(h) + " image");
  }
  cairo_surface_flush(img);
  unsigned char* data = cairo_image_surface_get_data(img);
  const int stride = cairo_image_surface_get_stride(img);
  for (int r = 0; r < h; ++r) {
    auto* row = reinterpret_cast<uint32_t*>(data + static_cast<size_t>(r) * static_cast<size_t>(stride));
    for (int c = 0; c < w; ++c) {
      const Rgb p = px[static_cast<size_t>(r) * static_cast<size_t>(w) + static_cast<size_t>(c)];
      row[c] = (uint32_t{p.r} << 16) | (uint32_t{p.g} << 8) | uint32_t{p.b};
    }
  }
  cairo_surface_mark_dirty(img);
  cairo_save(cr_);
  cairo_translate(cr_, x, y);
  cairo_scale(cr_, scale, scale);
  cairo_set_source_surface(cr_, img, 0, 0);
  cairo_pattern_set_filter(cairo_get_source(cr_), CAIRO_FILTER_NEAREST);
  cairo_rectangle(cr_, 0, 0, w, h);
  cairo_fill(cr_);
  cairo_restore(cr_);
  cairo_surface_destroy(img);
}

void Canvas::picture(const Picture& p, double x, double y) {
  cairo_save(cr_);
  cairo_set_source_surface(cr_, p.impl().rec, x, y);
  cairo_rectangle(cr_, x, y, p.width(), p.height());
  cairo_fill(cr_);
  cairo_restore(cr_);
}

void Canvas::rampBar(double x0, double y0, double x1, double y1) {
  cairo_pattern_t* g = cairo_pattern_create_linear(0, y1, 0, y0);
  for (int k = 0; k <= 4; ++k) {  // io::ramp is piecewise linear between 5 stops
    const Rgb c = ramp(k / 4.0);
    cairo_pattern_add_color_stop_rgb(g, k / 4.0, c.r / 255.0, c.g / 255.0, c.b / 255.0);
  }
  cairo_set_source(cr_, g);
  cairo_rectangle(cr_, x0, y0, x1 - x0, y1 - y0);
  cairo_fill(cr_);
  cairo_pattern_destroy(g);
}

Picture Canvas::finish() {
  const cairo_status_t st = cairo_status(cr_);
  cairo_destroy(cr_);
  cr_ = nullptr;
  if (st != CAIRO_STATUS_SUCCESS) throw std::runtime_error(std::string("cairo: ") + cairo_status_to_string(st));
  auto impl = std::make_shared<Picture::Impl>(w_, h_, rec_);
  rec_ = nullptr;
  return Picture(std::move(impl));
}

}  // namespace detail

Picture::Picture(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}
int Picture::width() const {
  return impl_->w;
}
int Picture::height() const {
  return impl_->h;
}

namespace {
// (called from C: nothing may be thrown through it)
cairo_status_t appendTo(void* closure, const unsigned char* data, unsigned int len) noexcept {
  try {
    static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), len);
    return CAIRO_STATUS_SUCCESS;
  } catch (...) {
    return CAIRO_STATUS_WRITE_ERROR;
  }
}

// Draws the recording onto `s` (white first) and finishes it.
void replayOnto(cairo_surface_t* s, const Picture::Impl& p) {
  cairo_t* cr = cairo_create(s);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  cairo_set_source_surface(cr, p.rec, 0, 0);
  cairo_paint(cr);
  const cairo_status_t st = cairo_status(cr);
  cairo_destroy(cr);
  cairo_surface_flush(s);
  if (st != CAIRO_STATUS_SUCCESS) throw std::runtime_error(std::string("cairo: ") + cairo_status_to_string(st));
}

cairo_surface_t* rasterOf(const Picture::Impl& p) {
  cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, p.w, p.h);
  try {
    replayOnto(s, p);
  } catch (...) {
    cairo_surface_destroy(s);
    throw;
  }
  return s;
}
}  // namespace

std::string Picture::encode(const std::string& format) const {
  std::string out;
  cairo_status_t st = CAIRO_STATUS_SUCCESS;
  if (format == "png") {
    cairo_surface_t* s = rasterOf(*impl_);
    st = cairo_surface_write_to_png_stream(s, appendTo, &out);
    cairo_surface_destroy(s);
  } else if (format == "svg" || format == "pdf") {
    cairo_surface_t* s = format == "svg" ? cairo_svg_surface_create_for_stream(appendTo, &out, impl_->w, impl_->h)
                                         : cairo_pdf_surface_create_for_stream(appendTo, &out, impl_->w, impl_->h);
    // SVG in pixels (cairo's default is points: a browser would show it 4/3 the PNG's size)
    if (format == "svg") cairo_svg_surface_set_document_unit(s, CAIRO_SVG_UNIT_PX);
    try {
      replayOnto(s, *impl_);
    } catch (...) {
      cairo_surface_destroy(s);
      throw;
    }
    cairo_surface_finish(s);
    st = cairo_surface_status(s);
    cairo_surface_destroy(s);
  } else {
    throw std::runtime_error("unknown picture format '" + format + "' (png, svg or pdf)");
  }
  if (st != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error("cairo cannot write " + format + ": " + cairo_status_to_string(st));
  return out;
}

void Picture::write(const std::string& path) const {
  const auto dot = path.rfind('.');
  std::string ext = dot == std::string::npos ? "" : path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext != "png" && ext != "svg" && ext != "pdf")
    throw std::runtime_error("'" + path + "': a picture is written as .png, .svg or .pdf");
  detail::writeNamed(path, [&] { return encode(ext); });
}

std::vector<uint8_t> Picture::rgb() const {
  cairo_surface_t* s = rasterOf(*impl_);
  const unsigned char* data = cairo_image_surface_get_data(s);
  const int stride = cairo_image_surface_get_stride(s);
  std::vector<uint8_t> out(static_cast<size_t>(impl_->w) * static_cast<size_t>(impl_->h) * 3);
  for (int r = 0; r < impl_->h; ++r) {
    const auto* row = reinterpret_cast<const uint32_t*>(data + static_cast<size_t>(r) * static_cast<size_t>(stride));
    for (int c = 0; c < impl_->w; ++c) {
      const size_t i = (static_cast<size_t>(r) * static_cast<size_t>(impl_->w) + static_cast<size_t>(c)) * 3;
      out[i] = static_cast<uint8_t>(row[c] >> 16);
      out[i + 1] = static_cast<uint8_t>(row[c] >> 8);
      out[i + 2] = static_cast<uint8_t>(row[c]);
    }
  }
  cairo_surface_destroy(s);
  return out;
}

Picture Picture::beside(const Picture& a, const Picture& b) {
  detail::Canvas c(a.width() + b.width(), std::max(a.height(), b.height()));
  c.picture(a, 0, 0);
  c.picture(b, a.width(), 0);
  return c.finish();
}

}  // namespace helimap::render

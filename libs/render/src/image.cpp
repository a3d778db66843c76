#include "helimap/render/image.hpp"

#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "font5x7.hpp"

namespace helimap::render {

void Image::clear(Rgb c) {
  for (size_t i = 0; i < px_.size(); i += 3) {
    px_[i] = c.r;
    px_[i + 1] = c.g;
    px_[i + 2] = c.b;
  }
}

void Image::set(int x, int y, Rgb c) {
  if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
  const size_t i = (size_t(y) * w_ + x) * 3;
  px_[i] = c.r;
  px_[i + 1] = c.g;
  px_[i + 2] = c.b;
}

void Image::blend(int x, int y, Rgb c, double a) {
  if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
  const size_t i = (size_t(y) * w_ + x) * 3;
  px_[i] = static_cast<uint8_t>(px_[i] * (1 - a) + c.r * a);
  px_[i + 1] = static_cast<uint8_t>(px_[i + 1] * (1 - a) + c.g * a);
  px_[i + 2] = static_cast<uint8_t>(px_[i + 2] * (1 - a) + c.b * a);
}

void Image::rect(int x0, int y0, int x1, int y1, Rgb c) {
  for (int y = std::max(0, y0); y < std::min(h_, y1); ++y)
    for (int x = std::max(0, x0); x < std::min(w_, x1); ++x) set(x, y, c);
}

void Image::line(double x0, double y0, double x1, double y1, Rgb c, int width) {
  const double len = std::hypot(x1 - x0, y1 - y0);
  const int steps = std::max(1, static_cast<int>(len * 2));
  for (int i = 0; i <= steps; ++i) {
    const double t = double(i) / steps;
    const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))),
              y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
    for (int dy = -(width / 2); dy <= width / 2; ++dy)
      for (int dx = -(width / 2); dx <= width / 2; ++dx) set(x + dx, y + dy, c);
  }
}

void Image::text(int x, int y, const std::string& s, Rgb c, int scale) {
  int cx = x;
  for (char ch : s) {
    const char u = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    if (u == ' ') {
      cx += 6 * scale;
      continue;
    }
    for (const auto& g : kFont)
      if (g.c == u) {
        for (int r = 0; r < 7; ++r)
          for (int b = 0; b < 5; ++b)
            if (g.rows[r] & (1 << (4 - b)))
              rect(cx + b * scale, y + r * scale, cx + (b + 1) * scale, y + (r + 1) * scale, c);
        break;
      }
    cx += 6 * scale;
  }
}

void Image::writePng(const std::string& path) const {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("cannot write '" + path + "'");
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    throw std::runtime_error("libpng failed writing '" + path + "'");
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(w_), static_cast<png_uint_32>(h_), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < h_; ++y) png_write_row(png, const_cast<png_bytep>(px_.data() + size_t(y) * w_ * 3));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

namespace {
constexpr Rgb kUnknown{58, 64, 76}, kFree{214, 218, 224}, kOutline{20, 20, 20}, kInk{25, 25, 25};
constexpr int kLegendW = 190, kMargin = 36;

struct Frame {
  const RenderOptions& o;
  int mw, mh;  // map pixels
  [[nodiscard]] double col(double east) const { return kMargin + (east - o.region.lo.y()) * o.px_per_m; }
  [[nodiscard]] double row(double north) const { return kMargin + (o.region.hi.x() - north) * o.px_per_m; }
};

Frame makeFrame(const RenderOptions& o) {
  const core::Vec3 s = o.region.size();
  return {o, static_cast<int>(std::ceil(s.y() * o.px_per_m)), static_cast<int>(std::ceil(s.x() * o.px_per_m))};
}

void decorate(Image& img, const Frame& f, const RenderOptions& o) {
  // building outlines
  if (o.world)
    for (const auto& b : o.world->buildings) {
      const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
      core::Vec3 p[4];
      const double hl = b.length / 2, hw = b.width / 2;
      const double u[4] = {hl, hl, -hl, -hl}, v[4] = {hw, -hw, -hw, hw};
      for (int k = 0; k < 4; ++k)
        p[k] = core::Vec3(b.center_n + c * u[k] - s * v[k], b.center_e + s * u[k] + c * v[k], 0);
      for (int k = 0; k < 4; ++k)
        img.line(f.col(p[k].y()), f.row(p[k].x()), f.col(p[(k + 1) % 4].y()), f.row(p[(k + 1) % 4].x()), kOutline, 1);
    }
  // flight paths
  for (const auto& path : o.paths)
    for (size_t i = 1; i < path.points.size(); ++i)
      img.line(f.col(path.points[i - 1].y()), f.row(path.points[i - 1].x()), f.col(path.points[i].y()),
               f.row(path.points[i].x()), path.color, 2);
  // frame
  img.line(kMargin, kMargin, kMargin + f.mw, kMargin, kInk);
  img.line(kMargin, kMargin + f.mh, kMargin + f.mw, kMargin + f.mh, kInk);
  img.line(kMargin, kMargin, kMargin, kMargin + f.mh, kInk);
  img.line(kMargin + f.mw, kMargin, kMargin + f.mw, kMargin + f.mh, kInk);
  // title
  img.text(kMargin, 12, o.title, kInk, 2);
  // north arrow (top-left inside the map)
  const int ax = kMargin + 22, ay = kMargin + 12;
  img.rect(ax - 16, ay - 6, ax + 17, ay + 52, {255, 255, 255});
  img.line(ax, ay + 40, ax, ay + 6, kInk, 3);
  img.line(ax, ay + 2, ax - 8, ay + 16, kInk, 2);
  img.line(ax, ay + 2, ax + 8, ay + 16, kInk, 2);
  img.text(ax - 4, ay + 42, "N", kInk, 1);
  // scale bar: 10 m (or 20 m on wide maps), bottom-left
  const double bar_m = o.region.size().y() > 120 ? 20 : 10;
  const int bx = kMargin + 10, by = kMargin + f.mh - 16, bw = static_cast<int>(bar_m * o.px_per_m);
  img.rect(bx - 4, by - 12, bx + bw + 40, by + 8, {255, 255, 255});
  img.rect(bx, by, bx + bw, by + 4, kInk);
  img.rect(bx, by - 4, bx + 2, by + 4, kInk);
  img.rect(bx + bw - 2, by - 4, bx + bw, by + 4, kInk);
  char lab[32];
  std::snprintf(lab, sizeof lab, "%.0f M", bar_m);
  img.text(bx + bw + 6, by - 3, lab, kInk, 1);
  // axis ticks every 20 m
  for (double e = std::ceil(o.region.lo.y() / 20) * 20; e <= o.region.hi.y(); e += 20) {
    std::snprintf(lab, sizeof lab, "%.0f", e);
    img.text(static_cast<int>(f.col(e)) - 6, kMargin + f.mh + 6, lab, kInk, 1);
  }
  for (double n = std::ceil(o.region.lo.x() / 20) * 20; n <= o.region.hi.x(); n += 20) {
    std::snprintf(lab, sizeof lab, "%.0f", n);
    img.text(2, static_cast<int>(f.row(n)) - 3, lab, kInk, 1);
  }
  img.text(kMargin + f.mw / 2 - 40, kMargin + f.mh + 18, "EAST (M)", kInk, 1);
}
}  // namespace

Image renderTopDown(const core::KdTree& map, const RenderOptions& o) {
  const Frame f = makeFrame(o);
  Image img(f.mw + 2 * kMargin + kLegendW, f.mh + 2 * kMargin + 10);
  std::vector<float> top(size_t(f.mw) * f.mh, NAN);    // highest occupied (height above ground)
  std::vector<uint8_t> state(size_t(f.mw) * f.mh, 0);  // 0 unknown, 1 free, 2 occupied
  map.leavesInBox(o.region, [&](const core::Leaf& l) {
    if (l.value == 0) return;
    const int c0 = std::max(0, static_cast<int>(std::floor((l.box.lo.y() - o.region.lo.y()) * o.px_per_m)));
    const int c1 = std::min(f.mw, static_cast<int>(std::ceil((l.box.hi.y() - o.region.lo.y()) * o.px_per_m)));
    const int r0 = std::max(0, static_cast<int>(std::floor((o.region.hi.x() - l.box.hi.x()) * o.px_per_m)));
    const int r1 = std::min(f.mh, static_cast<int>(std::ceil((o.region.hi.x() - l.box.lo.x()) * o.px_per_m)));
    const bool occ = l.value > o.occupied_threshold;
    const float height = static_cast<float>(-std::max(l.box.lo.z(), o.region.lo.z()));
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        const size_t k = size_t(r) * f.mw + c;
        if (occ) {
          state[k] = 2;
          if (std::isnan(top[k]) || height > top[k]) top[k] = height;
        } else if (state[k] == 0) {
          state[k] = 1;
        }
      }
  });
  const double hmax = std::max(1.0, -o.region.lo.z() > 60 ? 30.0 : -o.region.lo.z());
  for (int r = 0; r < f.mh; ++r)
    for (int c = 0; c < f.mw; ++c) {
      const size_t k = size_t(r) * f.mw + c;
      const Rgb col = state[k] == 2 ? ramp(top[k] / hmax) : state[k] == 1 ? kFree : kUnknown;
      img.set(kMargin + c, kMargin + r, col);
    }
  decorate(img, f, o);
  // legend
  const int lx = kMargin + f.mw + 16;
  int ly = kMargin;
  img.text(lx, ly, "OCCUPIED, BY", kInk, 1);
  img.text(lx, ly + 10, "HEIGHT (M):", kInk, 1);
  ly += 24;
  for (int i = 0; i < 100; ++i) img.rect(lx, ly + (99 - i), lx + 18, ly + (100 - i), ramp(i / 99.0));
  char lab[32];
  for (int k = 0; k <= 4; ++k) {
    std::snprintf(lab, sizeof lab, "%.0f", hmax * k / 4);
    img.text(lx + 24, ly + 96 - k * 24, lab, kInk, 1);
  }
  ly += 114;
  img.rect(lx, ly, lx + 18, ly + 12, kFree);
  img.text(lx + 24, ly + 3, "FREE", kInk, 1);
  ly += 18;
  img.rect(lx, ly, lx + 18, ly + 12, kUnknown);
  img.text(lx + 24, ly + 3, "UNKNOWN", kInk, 1);
  ly += 18;
  if (o.world) {
    img.line(lx, ly + 6, lx + 18, ly + 6, kOutline, 1);
    img.text(lx + 24, ly + 3, "TRUE OUTLINE", kInk, 1);
    ly += 18;
  }
  for (const auto& p : o.paths) {
    img.line(lx, ly + 6, lx + 18, ly + 6, p.color, 2);
    img.text(lx + 24, ly + 3, p.label, kInk, 1);
    ly += 18;
  }
  if (o.region.lo.z() > -500 || o.region.hi.z() < 500) {
    std::snprintf(lab, sizeof lab, "SLICE Z %.1f TO %.1f", o.region.lo.z(), o.region.hi.z());
    img.text(lx, ly + 6, lab, kInk, 1);
  } else {
    img.text(lx, ly + 6, "ALL HEIGHTS", kInk, 1);
  }
  return img;
}

Image renderDiff(const core::KdTree& a, const core::KdTree& b, const RenderOptions& o, DiffCounts& counts) {
  const Frame f = makeFrame(o);
  Image img(f.mw + 2 * kMargin + kLegendW, f.mh + 2 * kMargin + 10);
  img.rect(kMargin, kMargin, kMargin + f.mw, kMargin + f.mh, kFree);
  counts = {};
  auto cls = [&](int32_t v) { return v > o.occupied_threshold ? 2 : (v < 0 ? 1 : 0); };
  // compare on the leaves of a, refined by b's leaves inside each
  a.leavesInBox(o.region, [&](const core::Leaf& la) {
    b.leavesInBox(la.box, [&](const core::Leaf& lb) {
      const core::Box i{la.box.lo.cwiseMax(lb.box.lo), la.box.hi.cwiseMin(lb.box.hi)};
      if (!i.valid()) return;
      const int ca = cls(la.value), cb = cls(lb.value);
      Rgb col;
      if (ca == cb) {
        ++counts.same;
        return;
      }
      if (cb == 2) {
        ++counts.only_b_occupied;
        col = {215, 40, 40};
      } else if (ca == 2) {
        ++counts.only_a_occupied;
        col = {40, 80, 215};
      } else {
        ++counts.other;
        col = {235, 200, 40};
      }
      const int c0 = std::max(0, static_cast<int>(std::floor((i.lo.y() - o.region.lo.y()) * o.px_per_m)));
      const int c1 = std::min(f.mw, static_cast<int>(std::ceil((i.hi.y() - o.region.lo.y()) * o.px_per_m)));
      const int r0 = std::max(0, static_cast<int>(std::floor((o.region.hi.x() - i.hi.x()) * o.px_per_m)));
      const int r1 = std::min(f.mh, static_cast<int>(std::ceil((o.region.hi.x() - i.lo.x()) * o.px_per_m)));
      img.rect(kMargin + c0, kMargin + r0, kMargin + c1, kMargin + r1, col);
    });
  });
  decorate(img, f, o);
  const int lx = kMargin + f.mw + 16;
  img.rect(lx, kMargin, lx + 18, kMargin + 12, {215, 40, 40});
  img.text(lx + 24, kMargin + 3, "OCCUPIED IN B ONLY", kInk, 1);
  img.rect(lx, kMargin + 18, lx + 18, kMargin + 30, {40, 80, 215});
  img.text(lx + 24, kMargin + 21, "OCCUPIED IN A ONLY", kInk, 1);
  img.rect(lx, kMargin + 36, lx + 18, kMargin + 48, {235, 200, 40});
  img.text(lx + 24, kMargin + 39, "FREE/UNKNOWN CHANGED", kInk, 1);
  return img;
}

Image renderClasses(const std::vector<ClassifiedBox>& boxes, const std::vector<BoxClass>& classes,
                    const RenderOptions& o) {
  const Frame f = makeFrame(o);
  Image img(f.mw + 2 * kMargin + kLegendW, f.mh + 2 * kMargin + 10);
  img.rect(kMargin, kMargin, kMargin + f.mw, kMargin + f.mh, kFree);
  std::vector<int> best(size_t(f.mw) * f.mh, -1);  // class index drawn per pixel
  std::vector<size_t> counts(classes.size(), 0);
  for (const auto& b : boxes) {
    if (b.cls >= classes.size()) continue;
    ++counts[b.cls];
    if (!b.box.intersects(o.region)) continue;
    const int c0 = std::max(0, static_cast<int>(std::floor((b.box.lo.y() - o.region.lo.y()) * o.px_per_m)));
    const int c1 = std::min(f.mw, static_cast<int>(std::ceil((b.box.hi.y() - o.region.lo.y()) * o.px_per_m)));
    const int r0 = std::max(0, static_cast<int>(std::floor((o.region.hi.x() - b.box.hi.x()) * o.px_per_m)));
    const int r1 = std::min(f.mh, static_cast<int>(std::ceil((o.region.hi.x() - b.box.lo.x()) * o.px_per_m)));
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        int& k = best[size_t(r) * f.mw + c];
        if (k < 0 || classes[b.cls].priority > classes[size_t(k)].priority) k = b.cls;
      }
  }
  for (int r = 0; r < f.mh; ++r)
    for (int c = 0; c < f.mw; ++c)
      if (const int k = best[size_t(r) * f.mw + c]; k >= 0) img.set(kMargin + c, kMargin + r, classes[size_t(k)].color);
  decorate(img, f, o);
  const int lx = kMargin + f.mw + 16;
  int ly = kMargin;
  char lab[64];
  for (size_t i = 0; i < classes.size(); ++i, ly += 18) {
    img.rect(lx, ly, lx + 18, ly + 12, classes[i].color);
    std::snprintf(lab, sizeof lab, "%s (%zu)", classes[i].label.c_str(), counts[i]);
    img.text(lx + 24, ly + 3, lab, kInk, 1);
  }
  if (o.world) {
    img.line(lx, ly + 6, lx + 18, ly + 6, kOutline, 1);
    img.text(lx + 24, ly + 3, "TRUE OUTLINE", kInk, 1);
  }
  return img;
}

Image renderLocalWindow(const core::WindowFrame& m, const std::string& title, int px) {
  const auto& d = m.dims;
  const int mw = d[1] * px, mh = d[0] * px;
  Image img(mw + 2 * kMargin + kLegendW, mh + 2 * kMargin);
  const core::Vec3 o = m.origin;
  for (int x = 0; x < d[0]; ++x)
    for (int y = 0; y < d[1]; ++y) {
      int state = 0;
      double top = 0;
      for (int z = 0; z < d[2]; ++z) {
        const int32_t v = m.at(x, y, z);
        if (v > 0) {
          const double h = -(o.z() + z * m.cell_size_m);
          if (state != 2 || h > top) top = h;
          state = 2;
        } else if (v < 0 && state == 0) {
          state = 1;
        }
      }
      const Rgb c = state == 2 ? ramp(top / 30.0) : state == 1 ? kFree : kUnknown;
      img.rect(kMargin + y * px, kMargin + (d[0] - 1 - x) * px, kMargin + (y + 1) * px, kMargin + (d[0] - x) * px, c);
    }
  // the sensor
  const core::Vec3 s = m.sensor_offset / m.cell_size_m;
  const int sx = kMargin + static_cast<int>(s.y() * px), sy = kMargin + static_cast<int>((d[0] - s.x()) * px);
  img.rect(sx - 4, sy - 4, sx + 5, sy + 5, {230, 30, 30});
  img.text(kMargin, 12, title, kInk, 2);
  const int lx = kMargin + mw + 16;
  char lab[96];
  std::snprintf(lab, sizeof lab, "ORIGIN N %.1f", o.x());
  img.text(lx, kMargin, lab, kInk, 1);
  std::snprintf(lab, sizeof lab, "       E %.1f", o.y());
  img.text(lx, kMargin + 10, lab, kInk, 1);
  std::snprintf(lab, sizeof lab, "CELL %.2f M", m.cell_size_m);
  img.text(lx, kMargin + 24, lab, kInk, 1);
  std::snprintf(lab, sizeof lab, "%dX%dX%d CELLS", d[0], d[1], d[2]);
  img.text(lx, kMargin + 34, lab, kInk, 1);
  img.rect(lx, kMargin + 52, lx + 9, kMargin + 61, {230, 30, 30});
  img.text(lx + 14, kMargin + 53, "SENSOR", kInk, 1);
  img.rect(lx, kMargin + 68, lx + 9, kMargin + 77, kFree);
  img.text(lx + 14, kMargin + 69, "FREE", kInk, 1);
  img.rect(lx, kMargin + 84, lx + 9, kMargin + 93, kUnknown);
  img.text(lx + 14, kMargin + 85, "UNKNOWN", kInk, 1);
  img.rect(lx, kMargin + 100, lx + 9, kMargin + 109, ramp(0.3));
  img.text(lx + 14, kMargin + 101, "OCCUPIED", kInk, 1);
  img.text(kMargin, kMargin + mh + 8, "NORTH UP, EAST RIGHT", kInk, 1);
  return img;
}

namespace {
std::string tickLabel(double v) {
  char b[32];
  const double a = std::fabs(v);
  if (a >= 1000 || a == 0)
    std::snprintf(b, sizeof b, "%.0f", v);
  else if (a >= 10)
    std::snprintf(b, sizeof b, "%.1f", v);
  else
    std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}
}  // namespace

Image renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                  const std::vector<ChartSeries>& series, int width, int panel_height) {
  if (series.empty()) throw std::invalid_argument("chart: no series");
  if (x.size() < 2) throw std::invalid_argument("chart: fewer than 2 points");
  for (double v : x)
    if (!std::isfinite(v)) throw std::invalid_argument("chart: an x value is not finite");
  const int left = 90, right = 30, top = 40, gap = 40, bottom = 50;
  const int height = top + static_cast<int>(series.size()) * (panel_height + gap) + bottom - gap;
  Image img(width, height);
  const Rgb ink{40, 40, 40}, grid{225, 225, 225};
  img.text(left, 12, title, ink, 2);
  const double x0 = *std::min_element(x.begin(), x.end()), x1 = *std::max_element(x.begin(), x.end());
  const double xs = x1 > x0 ? (width - left - right) / (x1 - x0) : 1.0;
  for (size_t k = 0; k < series.size(); ++k) {
    const auto& sr = series[k];
    const int py = top + static_cast<int>(k) * (panel_height + gap);
    const size_t n = std::min(x.size(), sr.y.size());
    double y0 = 0, y1 = 0;
    for (size_t i = 0; i < n; ++i)
      if (std::isfinite(sr.y[i])) y1 = std::max(y1, sr.y[i]), y0 = std::min(y0, sr.y[i]);
    if (y1 <= y0) y1 = y0 + 1;
    const double ys = panel_height / (y1 - y0);
    auto X = [&](double v) { return left + (v - x0) * xs; };
    auto Y = [&](double v) { return py + panel_height - (v - y0) * ys; };
    for (int t = 0; t <= 5; ++t) {
      const double yv = y0 + (y1 - y0) * t / 5.0, xv = x0 + (x1 - x0) * t / 5.0;
      img.line(left, Y(yv), width - right, Y(yv), grid);
      img.line(X(xv), py, X(xv), py + panel_height, grid);
      const std::string yl = tickLabel(yv);
      img.text(left - 8 - 6 * static_cast<int>(yl.size()), static_cast<int>(Y(yv)) - 3, yl, ink);
      if (k + 1 == series.size()) {
        const std::string xl = tickLabel(xv);
        img.text(static_cast<int>(X(xv)) - 3 * static_cast<int>(xl.size()), py + panel_height + 8, xl, ink);
      }
    }
    img.line(left, py, left, py + panel_height, ink);
    img.line(left, py + panel_height, width - right, py + panel_height, ink);
    img.text(left + 8, py + 6, sr.label, sr.color);
    for (size_t i = 1; i < n; ++i)
      if (std::isfinite(sr.y[i - 1]) && std::isfinite(sr.y[i]))
        img.line(X(x[i - 1]), Y(sr.y[i - 1]), X(x[i]), Y(sr.y[i]), sr.color, 2);
  }
  img.text(left + (width - left - right) / 2 - 3 * static_cast<int>(x_label.size()), height - 20, x_label, ink);
  return img;
}

}  // namespace helimap::render

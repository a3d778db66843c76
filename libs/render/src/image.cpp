#include "helimap/render/image.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "canvas.hpp"

namespace helimap::render {

using detail::Align;
using detail::Canvas;

namespace {
constexpr Rgb kUnknown{58, 64, 76}, kFree{214, 218, 224}, kOutline{20, 20, 20}, kInk{25, 25, 25}, kWhite{255, 255, 255},
    kGrid{228, 228, 228}, kSensor{230, 30, 30};
constexpr int kLeft = 56, kTop = 48, kRight = 230, kBottom = 48;
constexpr double kTitlePx = 17, kLabelPx = 11.5, kTickPx = 10.5;

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// "Nice" tick positions covering [lo, hi]: steps of 1, 2 or 5 times a power of ten.
std::vector<double> niceTicks(double lo, double hi, int want = 5) {
  if (!(hi > lo)) hi = lo + 1;
  const double raw = (hi - lo) / std::max(1, want);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (raw <= m * mag * 1.0001) {
      step = m * mag;
      break;
    }
  std::vector<double> t;
  for (double v = std::floor(lo / step + 1e-9) * step; v <= hi + step * 1e-9 && t.size() < 100; v += step)
    t.push_back(std::fabs(v) < step * 1e-9 ? 0.0 : v);
  if (t.size() < 2) t = {lo, hi};
  return t;
}

// As many decimals as the step needs (a step of 0.002 shows 100.002 as such).
std::string tickLabel(double v, double step) {
  if (step >= 1 || v == 0) return fmt("%.0f", v);
  const int decimals = std::clamp(static_cast<int>(std::ceil(-std::log10(step) - 1e-9)), 1, 12);
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  return b;
}

struct Frame {
  const RenderOptions& o;
  int mw, mh;  // map pixels
  [[nodiscard]] double col(double east) const { return kLeft + (east - o.region.lo.y()) * o.px_per_m; }
  [[nodiscard]] double row(double north) const { return kTop + (o.region.hi.x() - north) * o.px_per_m; }
  // pixel columns/rows [c0, c1) x [r0, r1) a box covers, clipped to the map
  void span(const core::Box& b, int& c0, int& c1, int& r0, int& r1) const {
    c0 = std::max(0, static_cast<int>(std::floor((b.lo.y() - o.region.lo.y()) * o.px_per_m)));
    c1 = std::min(mw, static_cast<int>(std::ceil((b.hi.y() - o.region.lo.y()) * o.px_per_m)));
    r0 = std::max(0, static_cast<int>(std::floor((o.region.hi.x() - b.hi.x()) * o.px_per_m)));
    r1 = std::min(mh, static_cast<int>(std::ceil((o.region.hi.x() - b.lo.x()) * o.px_per_m)));
  }
};

Frame makeFrame(const RenderOptions& o) {
  const core::Vec3 s = o.region.size();
  if (!(o.px_per_m > 0) || !std::isfinite(o.px_per_m) || !o.region.valid() || !std::isfinite(s.x()) ||
      !std::isfinite(s.y()))
    throw std::invalid_argument("picture: the region or px_per_m is not a valid view");
  const double mw = std::ceil(s.y() * o.px_per_m), mh = std::ceil(s.x() * o.px_per_m);
  if (mw < 1 || mh < 1 || mw > 20000 || mh > 20000)
    throw std::invalid_argument("picture: the map would be " + fmt("%.0f", mw) + " x " + fmt("%.0f", mh) +
                                " pixels (1..20000 each)");
  return {o, static_cast<int>(mw), static_cast<int>(mh)};
}

Canvas mapCanvas(const Frame& f) {
  return Canvas(f.mw + kLeft + kRight, f.mh + kTop + kBottom);
}

void decorate(Canvas& cv, const Frame& f, const RenderOptions& o) {
  cairo_t* cr = cv.cr();
  cairo_save(cr);
  cairo_rectangle(cr, kLeft, kTop, f.mw, f.mh);
  cairo_clip(cr);
  // building outlines
  if (o.world)
    for (const auto& b : o.world->buildings) {
      const double c = std::cos(b.yaw_rad), s = std::sin(b.yaw_rad);
      const double hl = b.length / 2, hw = b.width / 2;
      const double u[4] = {hl, hl, -hl, -hl}, v[4] = {hw, -hw, -hw, hw};
      std::vector<std::pair<double, double>> pts;
      for (int k = 0; k <= 4; ++k)
        pts.emplace_back(f.col(b.center_e + s * u[k % 4] + c * v[k % 4]),
                         f.row(b.center_n + c * u[k % 4] - s * v[k % 4]));
      cv.polyline(pts, kOutline, 1.2);
    }
  // flight paths
  for (const auto& path : o.paths) {
    std::vector<std::pair<double, double>> pts;
    for (const auto& p : path.points) pts.emplace_back(f.col(p.y()), f.row(p.x()));
    cv.polyline(pts, path.color, 2.0);
  }
  cairo_restore(cr);
  cv.outline(kLeft, kTop, kLeft + f.mw, kTop + f.mh, kInk, 1.0);
  cv.text(kLeft, 14, o.title, kTitlePx, kInk, Align::kLeft, true);
  // north arrow (top-left inside the map)
  const double ax = kLeft + 24, ay = kTop + 10;
  cv.rect(ax - 16, ay - 4, ax + 16, ay + 52, kWhite, 0.85);
  cv.polygon({{ax, ay}, {ax - 8, ay + 22}, {ax, ay + 17}, {ax + 8, ay + 22}}, kInk);
  cv.line(ax, ay + 17, ax, ay + 32, kInk, 2.5);
  cv.text(ax, ay + 33, "N", 12, kInk, Align::kCenter, true);
  // scale bar: 10 m (20 m on wide maps), bottom-left inside the map
  const double bar_m = o.region.size().y() > 120 ? 20 : 10, bw = bar_m * o.px_per_m;
  const double bx = kLeft + 12, by = kTop + f.mh - 14;
  cv.rect(bx - 6, by - 18, bx + bw + 44, by + 8, kWhite, 0.85);
  cv.rect(bx, by - 2, bx + bw, by + 2, kInk);
  cv.rect(bx, by - 6, bx + 1.5, by + 4, kInk);
  cv.rect(bx + bw - 1.5, by - 6, bx + bw, by + 4, kInk);
  cv.text(bx + bw + 6, by - 8, fmt("%.0f m", bar_m), kTickPx, kInk);
  // axes: ticks and labels
  const auto east = niceTicks(o.region.lo.y(), o.region.hi.y(), 7),
             north = niceTicks(o.region.lo.x(), o.region.hi.x(), 7);
  const double es = east.size() > 1 ? east[1] - east[0] : 1, ns = north.size() > 1 ? north[1] - north[0] : 1;
  for (double e : east) {
    if (e < o.region.lo.y() || e > o.region.hi.y()) continue;
    cv.line(f.col(e), kTop + f.mh, f.col(e), kTop + f.mh + 4, kInk, 1);
    cv.text(f.col(e), kTop + f.mh + 6, tickLabel(e, es), kTickPx, kInk, Align::kCenter);
  }
  for (double n : north) {
    if (n < o.region.lo.x() || n > o.region.hi.x()) continue;
    cv.line(kLeft - 4, f.row(n), kLeft, f.row(n), kInk, 1);
    cv.text(kLeft - 6, f.row(n) - 7, tickLabel(n, ns), kTickPx, kInk, Align::kRight);
  }
  cv.text(kLeft + f.mw / 2.0, kTop + f.mh + 22, "east (m)", kLabelPx, kInk, Align::kCenter);
  cv.text(12, kTop + f.mh / 2.0, "north (m)", kLabelPx, kInk, Align::kCenter, false, 90);
}

// The legend column, right of the map.
struct Legend {
  Canvas& cv;
  double x, y;
  void swatch(Rgb c, const std::string& label) {
    cv.rect(x, y, x + 18, y + 12, c);
    cv.outline(x, y, x + 18, y + 12, {120, 120, 120}, 0.6);
    cv.text(x + 25, y - 1, label, kLabelPx, kInk);
    y += 19;
  }
  void stroke(Rgb c, double width, const std::string& label) {
    cv.line(x, y + 6, x + 18, y + 6, c, width);
    cv.text(x + 25, y - 1, label, kLabelPx, kInk);
    y += 19;
  }
  void note(const std::string& s, bool bold = false) {
    cv.text(x, y, s, kLabelPx, kInk, Align::kLeft, bold);
    y += 17;
  }
};

void pathLegend(Legend& lg, const RenderOptions& o) {
  if (o.world) lg.stroke(kOutline, 1.2, "true outline");
  for (const auto& p : o.paths) lg.stroke(p.color, 2.0, p.label);
}
}  // namespace

Picture renderTopDown(const core::KdTree& map, const RenderOptions& o) {
  const Frame f = makeFrame(o);
  Canvas cv = mapCanvas(f);
  const size_t n = static_cast<size_t>(f.mw) * static_cast<size_t>(f.mh);
  std::vector<float> top(n, NAN);    // highest occupied (height above ground)
  std::vector<uint8_t> state(n, 0);  // 0 unknown, 1 free, 2 occupied
  map.leavesInBox(o.region, [&](const core::Leaf& l) {
    if (l.value == 0) return;
    int c0, c1, r0, r1;
    f.span(l.box, c0, c1, r0, r1);
    const bool occ = l.value > o.occupied_threshold;
    const float height = static_cast<float>(-std::max(l.box.lo.z(), o.region.lo.z()));
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        const size_t k = static_cast<size_t>(r) * static_cast<size_t>(f.mw) + static_cast<size_t>(c);
        if (occ) {
          state[k] = 2;
          if (std::isnan(top[k]) || height > top[k]) top[k] = height;
        } else if (state[k] == 0) {
          state[k] = 1;
        }
      }
  });
  const double hmax = o.ramp_top_m > 0 ? o.ramp_top_m : std::max(1.0, -o.region.lo.z() > 60 ? 30.0 : -o.region.lo.z());
  std::vector<Rgb> px(n);
  for (size_t k = 0; k < n; ++k) px[k] = state[k] == 2 ? ramp(top[k] / hmax) : state[k] == 1 ? kFree : kUnknown;
  cv.raster(kLeft, kTop, f.mw, f.mh, px);
  decorate(cv, f, o);
  Legend lg{cv, kLeft + f.mw + 18.0, static_cast<double>(kTop)};
  lg.note("occupied, by height");
  lg.note("above ground (m)");
  const double by = lg.y + 4, bh = 110;
  cv.rampBar(lg.x, by, lg.x + 18, by + bh);
  cv.outline(lg.x, by, lg.x + 18, by + bh, {120, 120, 120}, 0.6);
  for (double t : niceTicks(0, hmax, 4)) {
    if (t > hmax + 1e-9) continue;
    const double yy = by + bh - bh * t / hmax;
    cv.line(lg.x + 18, yy, lg.x + 22, yy, kInk, 1);
    cv.text(lg.x + 25, yy - 7, fmt("%.0f", t), kTickPx, kInk);
  }
  lg.y = by + bh + 14;
  lg.swatch(kFree, "free");
  lg.swatch(kUnknown, "unknown");
  pathLegend(lg, o);
  lg.y += 6;
  if (o.region.lo.z() > -500 || o.region.hi.z() < 500) {
    lg.note("slice: " + fmt("%.1f", -o.region.hi.z()) + " to " + fmt("%.1f", -o.region.lo.z()) + " m");
    lg.note("above ground");
  } else {
    lg.note("all heights");
  }
  return cv.finish();
}

Picture renderDiff(const core::KdTree& a, const core::KdTree& b, const RenderOptions& o, DiffCounts& counts) {
  const Frame f = makeFrame(o);
  Canvas cv = mapCanvas(f);
  constexpr Rgb kOnlyB{215, 40, 40}, kOnlyA{40, 80, 215}, kOther{235, 200, 40};
  std::vector<Rgb> px(static_cast<size_t>(f.mw) * static_cast<size_t>(f.mh), kFree);
  counts = {};
  auto cls = [&](int32_t v) { return v > o.occupied_threshold ? 2 : (v < 0 ? 1 : 0); };
  // compare on the leaves of a, refined by b's leaves inside each
  a.leavesInBox(o.region, [&](const core::Leaf& la) {
    b.leavesInBox(la.box, [&](const core::Leaf& lb) {
      const core::Box i{la.box.lo.cwiseMax(lb.box.lo), la.box.hi.cwiseMin(lb.box.hi)};
      if (!i.valid()) return;
      const int ca = cls(la.value), cb = cls(lb.value);
      if (ca == cb) {
        ++counts.same;
        return;
      }
      Rgb col = kOther;
      if (cb == 2) {
        ++counts.only_b_occupied;
        col = kOnlyB;
      } else if (ca == 2) {
        ++counts.only_a_occupied;
        col = kOnlyA;
      } else {
        ++counts.other;
      }
      int c0, c1, r0, r1;
      f.span(i, c0, c1, r0, r1);
      for (int r = r0; r < r1; ++r)
        for (int c = c0; c < c1; ++c)
          px[static_cast<size_t>(r) * static_cast<size_t>(f.mw) + static_cast<size_t>(c)] = col;
    });
  });
  cv.raster(kLeft, kTop, f.mw, f.mh, px);
  decorate(cv, f, o);
  Legend lg{cv, kLeft + f.mw + 18.0, static_cast<double>(kTop)};
  lg.swatch(kOnlyB, "occupied in B only (" + std::to_string(counts.only_b_occupied) + ")");
  lg.swatch(kOnlyA, "occupied in A only (" + std::to_string(counts.only_a_occupied) + ")");
  lg.swatch(kOther, "free/unknown changed (" + std::to_string(counts.other) + ")");
  lg.swatch(kFree, "the same");
  pathLegend(lg, o);
  return cv.finish();
}

Picture renderClasses(const std::vector<ClassifiedBox>& boxes, const std::vector<BoxClass>& classes,
                      const RenderOptions& o) {
  const Frame f = makeFrame(o);
  Canvas cv = mapCanvas(f);
  std::vector<int> best(static_cast<size_t>(f.mw) * static_cast<size_t>(f.mh), -1);  // class drawn per pixel
  std::vector<size_t> counts(classes.size(), 0);
  for (const auto& b : boxes) {
    if (b.cls >= classes.size()) continue;
    ++counts[b.cls];
    if (!b.box.intersects(o.region)) continue;
    int c0, c1, r0, r1;
    f.span(b.box, c0, c1, r0, r1);
    for (int r = r0; r < r1; ++r)
      for (int c = c0; c < c1; ++c) {
        int& k = best[static_cast<size_t>(r) * static_cast<size_t>(f.mw) + static_cast<size_t>(c)];
        if (k < 0 || classes[b.cls].priority > classes[static_cast<size_t>(k)].priority) k = b.cls;
      }
  }
  std::vector<Rgb> px(best.size(), kFree);
  for (size_t i = 0; i < best.size(); ++i)
    if (best[i] >= 0) px[i] = classes[static_cast<size_t>(best[i])].color;
  cv.raster(kLeft, kTop, f.mw, f.mh, px);
  decorate(cv, f, o);
  Legend lg{cv, kLeft + f.mw + 18.0, static_cast<double>(kTop)};
  for (size_t i = 0; i < classes.size(); ++i)
    lg.swatch(classes[i].color, classes[i].label + " (" + std::to_string(counts[i]) + ")");
  pathLegend(lg, o);
  return cv.finish();
}

Picture renderLocalWindow(const core::WindowFrame& m, const std::string& title, int px) {
  const auto& d = m.dims;
  if (px < 1 || px > 64 || d[0] < 1 || d[1] < 1 || d[2] < 1 || static_cast<long long>(d[0]) * px > 20000 ||
      static_cast<long long>(d[1]) * px > 20000)
    throw std::invalid_argument("local window picture: " + std::to_string(d[0]) + "x" + std::to_string(d[1]) +
                                " cells at " + std::to_string(px) + " px per cell is out of range");
  const int mw = d[1] * px, mh = d[0] * px;
  Canvas cv(mw + kLeft + kRight, mh + kTop + kBottom);
  const core::Vec3 o = m.origin;
  // one pixel per column, north (x) up: row r is x = d0-1-r, column c is y = c
  std::vector<Rgb> cells(static_cast<size_t>(d[0]) * static_cast<size_t>(d[1]), kUnknown);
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
      cells[static_cast<size_t>(d[0] - 1 - x) * static_cast<size_t>(d[1]) + static_cast<size_t>(y)] =
          state == 2   ? ramp(top / 30.0)
          : state == 1 ? kFree
                       : kUnknown;
    }
  cv.raster(kLeft, kTop, d[1], d[0], cells, px);
  cv.outline(kLeft, kTop, kLeft + mw, kTop + mh, kInk, 1.0);
  // the sensor
  const core::Vec3 s = m.sensor_offset / m.cell_size_m;
  const double sx = kLeft + s.y() * px, sy = kTop + (d[0] - s.x()) * px;
  cairo_t* cr = cv.cr();
  cairo_arc(cr, sx, sy, 5, 0, 2 * 3.14159265358979323846);
  cv.source(kSensor);
  cairo_fill_preserve(cr);
  cv.source(kWhite);
  cairo_set_line_width(cr, 1.2);
  cairo_stroke(cr);
  cv.text(kLeft, 14, title, kTitlePx, kInk, Align::kLeft, true);
  Legend lg{cv, kLeft + mw + 18.0, static_cast<double>(kTop)};
  lg.note("origin: N " + fmt("%.1f", o.x()) + " m, E " + fmt("%.1f", o.y()) + " m");
  lg.note("cell " + fmt("%.2f", m.cell_size_m) + " m");
  lg.note(std::to_string(d[0]) + " x " + std::to_string(d[1]) + " x " + std::to_string(d[2]) + " cells");
  lg.y += 6;
  lg.swatch(kSensor, "sensor");
  lg.swatch(kFree, "free");
  lg.swatch(kUnknown, "unknown");
  lg.note("occupied, by height (m)");
  const double by = lg.y + 2, bh = 90;
  cv.rampBar(lg.x, by, lg.x + 18, by + bh);
  for (double t : {0.0, 10.0, 20.0, 30.0}) {
    const double yy = by + bh - bh * t / 30.0;
    cv.line(lg.x + 18, yy, lg.x + 22, yy, kInk, 1);
    cv.text(lg.x + 25, yy - 7, fmt("%.0f", t), kTickPx, kInk);
  }
  cv.text(kLeft, kTop + mh + 8, "north up, east right", kLabelPx, kInk);
  return cv.finish();
}

// ---------------------------------------------------------------------------
// Charts

namespace {
struct Axis {
  double lo, hi;
  std::vector<double> ticks;
  double step;
};

Axis axisFor(double lo, double hi, bool from_zero, int want = 5) {
  if (from_zero) lo = std::min(lo, 0.0), hi = std::max(hi, 0.0);
  if (!(hi > lo)) hi = lo + 1;
  Axis a{lo, hi, niceTicks(lo, hi, want), 1};
  if (a.ticks.size() > 1) a.step = a.ticks[1] - a.ticks[0];
  a.lo = std::min(a.lo, a.ticks.front());
  if (a.ticks.back() < hi) a.ticks.push_back(a.ticks.back() + a.step);
  a.hi = a.ticks.back();
  return a;
}

// The legend of several series: a column right of the plots.
void seriesLegend(Canvas& cv, double x, double y, const std::vector<ChartSeries>& series) {
  for (const auto& s : series) {
    cv.rect(x, y + 2, x + 16, y + 12, s.color);
    cv.text(x + 22, y - 1, s.label, kTickPx, kInk);
    y += 16;
  }
}
}  // namespace

Picture renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                    const std::vector<ChartPanel>& panels, int width, int panel_height) {
  if (panels.empty()) throw std::invalid_argument("chart: no series");
  for (const auto& p : panels)
    if (p.series.empty()) throw std::invalid_argument("chart: a panel without series");
  if (x.size() < 2) throw std::invalid_argument("chart: fewer than 2 points");
  for (double v : x)
    if (!std::isfinite(v)) throw std::invalid_argument("chart: an x value is not finite");
  size_t legend_rows = 0;
  bool any_legend = false;
  for (const auto& p : panels)
    if (p.series.size() > 1) any_legend = true, legend_rows = std::max(legend_rows, p.series.size());
  const int left = 84, right = any_legend ? 190 : 30, top = 64, gap = 54, bottom = 52;
  panel_height = std::max(panel_height, static_cast<int>(legend_rows) * 16 + 10);
  const int height = top + static_cast<int>(panels.size()) * (panel_height + gap) + bottom - gap;
  Canvas cv(width, height);
  cv.text(left, 14, title, kTitlePx, kInk, Align::kLeft, true);
  const double x0 = *std::min_element(x.begin(), x.end()), x1 = *std::max_element(x.begin(), x.end());
  const Axis xa = axisFor(x0, x1, false, 8);
  const double pw = width - left - right;
  auto X = [&](double v) { return left + (v - xa.lo) / (xa.hi - xa.lo) * pw; };
  for (size_t k = 0; k < panels.size(); ++k) {
    const auto& panel = panels[k];
    const double py = top + static_cast<double>(k) * (panel_height + gap);
    double lo = 0, hi = 0;
    bool any = false;
    for (const auto& s : panel.series)
      for (size_t i = 0; i < std::min(x.size(), s.y.size()); ++i)
        if (std::isfinite(s.y[i])) {
          lo = any ? std::min(lo, s.y[i]) : s.y[i];
          hi = any ? std::max(hi, s.y[i]) : s.y[i];
          any = true;
        }
    const Axis ya = axisFor(lo, hi, true);
    auto Y = [&](double v) { return py + panel_height - (v - ya.lo) / (ya.hi - ya.lo) * panel_height; };
    for (double t : ya.ticks) {
      cv.line(left, Y(t), left + pw, Y(t), kGrid, 1);
      cv.text(left - 6, Y(t) - 7, tickLabel(t, ya.step), kTickPx, kInk, Align::kRight);
    }
    for (double t : xa.ticks) {
      cv.line(X(t), py, X(t), py + panel_height, kGrid, 1);
      if (k + 1 == panels.size())
        cv.text(X(t), py + panel_height + 6, tickLabel(t, xa.step), kTickPx, kInk, Align::kCenter);
    }
    cv.line(left, py, left, py + panel_height, kInk, 1);
    cv.line(left, py + panel_height, left + pw, py + panel_height, kInk, 1);
    const std::string yl = !panel.y_label.empty() ? panel.y_label : panel.series.front().label;
    cv.text(left, py - 19, yl, kLabelPx, panel.series.size() == 1 ? panel.series.front().color : kInk, Align::kLeft,
            true);
    cairo_save(cv.cr());
    cairo_rectangle(cv.cr(), left, py - 2, pw, panel_height + 4);
    cairo_clip(cv.cr());
    for (const auto& s : panel.series) {
      std::vector<std::pair<double, double>> run;
      const size_t n = std::min(x.size(), s.y.size());
      for (size_t i = 0; i <= n; ++i) {
        if (i < n && std::isfinite(s.y[i])) {
          run.emplace_back(X(x[i]), Y(s.y[i]));
          continue;
        }
        if (run.size() == 1) run.push_back({run[0].first + 0.5, run[0].second});
        cv.polyline(run, s.color, 1.8);
        run.clear();
      }
    }
    cairo_restore(cv.cr());
    if (panel.series.size() > 1) seriesLegend(cv, left + pw + 14, py, panel.series);
  }
  cv.text(left + pw / 2, height - 22, x_label, kLabelPx, kInk, Align::kCenter);
  return cv.finish();
}

Picture renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                    const std::vector<ChartSeries>& series, int width, int panel_height) {
  std::vector<ChartPanel> panels;
  for (const auto& s : series) panels.push_back({"", {s}});
  return renderChart(title, x_label, x, panels, width, panel_height);
}

Picture renderHistogram(const std::string& title, const std::string& x_label, const std::string& y_label,
                        const std::vector<std::string>& bins, const std::vector<ChartSeries>& series, int width,
                        int height) {
  if (bins.empty()) throw std::invalid_argument("histogram: no bins");
  if (series.empty()) throw std::invalid_argument("histogram: no series");
  double hi = 0;
  for (const auto& s : series) {
    if (s.y.size() != bins.size())
      throw std::invalid_argument("histogram: series '" + s.label + "' has " + std::to_string(s.y.size()) +
                                  " values for " + std::to_string(bins.size()) + " bins");
    for (double v : s.y) {
      if (!std::isfinite(v) || v < 0) throw std::invalid_argument("histogram: a count is negative or not finite");
      hi = std::max(hi, v);
    }
  }
  const int left = 84, right = series.size() > 1 ? 190 : 30, top = 62, bottom = 62;
  Canvas cv(width, height);
  cv.text(left, 14, title, kTitlePx, kInk, Align::kLeft, true);
  const double pw = width - left - right, ph = height - top - bottom;
  const Axis ya = axisFor(0, hi, true);
  auto Y = [&](double v) { return top + ph - (v - ya.lo) / (ya.hi - ya.lo) * ph; };
  for (double t : ya.ticks) {
    cv.line(left, Y(t), left + pw, Y(t), kGrid, 1);
    cv.text(left - 6, Y(t) - 7, tickLabel(t, ya.step), kTickPx, kInk, Align::kRight);
  }
  const double bw = pw / static_cast<double>(bins.size());
  const double bar = bw * 0.8 / static_cast<double>(series.size());
  for (size_t b = 0; b < bins.size(); ++b) {
    const double bx = left + bw * static_cast<double>(b) + bw * 0.1;
    for (size_t k = 0; k < series.size(); ++k)
      if (series[k].y[b] > 0)
        cv.rect(bx + bar * static_cast<double>(k), Y(series[k].y[b]), bx + bar * static_cast<double>(k + 1) - 0.5, Y(0),
                series[k].color);
    cv.text(left + bw * (static_cast<double>(b) + 0.5), top + ph + 6, bins[b], kTickPx, kInk, Align::kCenter);
  }
  cv.line(left, top, left, top + ph, kInk, 1);
  cv.line(left, top + ph, left + pw, top + ph, kInk, 1);
  cv.text(left, top - 19, y_label, kLabelPx, kInk, Align::kLeft, true);
  if (series.size() > 1) seriesLegend(cv, left + pw + 14, top, series);
  cv.text(left + pw / 2, height - 24, x_label, kLabelPx, kInk, Align::kCenter);
  return cv.finish();
}

Picture renderTimeline(const std::string& title, const std::string& x_label, const std::vector<std::string>& rows,
                       const std::vector<Span>& spans, const std::vector<SpanKind>& legend, int width) {
  if (rows.empty()) throw std::invalid_argument("timeline: no rows");
  double t0 = 0, t1 = 0;
  bool any = false;
  for (const auto& s : spans) {
    if (s.row >= rows.size())
      throw std::invalid_argument("timeline: a span on row " + std::to_string(s.row) + " of " +
                                  std::to_string(rows.size()));
    if (!std::isfinite(s.t0) || !std::isfinite(s.t1) || s.t1 < s.t0)
      throw std::invalid_argument("timeline: a span ends before it starts or is not finite");
    t0 = any ? std::min(t0, s.t0) : s.t0;
    t1 = any ? std::max(t1, s.t1) : s.t1;
    any = true;
  }
  const int row_h = 26, left = 84, right = legend.empty() ? 30 : 190, top = 50, bottom = 52;
  const int height = top + static_cast<int>(rows.size()) * row_h + bottom;
  Canvas cv(width, std::max(height, top + static_cast<int>(legend.size()) * 16 + bottom));
  cv.text(left, 14, title, kTitlePx, kInk, Align::kLeft, true);
  const Axis xa = axisFor(t0, t1, false, 8);
  const double pw = width - left - right, ph = static_cast<double>(rows.size()) * row_h;
  auto X = [&](double v) { return left + (v - xa.lo) / (xa.hi - xa.lo) * pw; };
  for (double t : xa.ticks) {
    cv.line(X(t), top, X(t), top + ph, kGrid, 1);
    cv.text(X(t), top + ph + 6, tickLabel(t, xa.step), kTickPx, kInk, Align::kCenter);
  }
  for (size_t r = 0; r < rows.size(); ++r) {
    const double ry = top + static_cast<double>(r) * row_h;
    if (r % 2 == 1) cv.rect(left, ry, left + pw, ry + row_h, {246, 246, 246});
    cv.text(left - 8, ry + row_h / 2.0 - 7, rows[r], kLabelPx, kInk, Align::kRight);
  }
  for (const auto& s : spans) {
    const double ry = top + static_cast<double>(s.row) * row_h;
    if (s.t1 > s.t0)  // at its true width: many short spans in a pixel shade it by their share of its time
      cv.rect(X(s.t0), ry + 5, X(s.t1), ry + row_h - 5, s.color);
    else
      cv.line(X(s.t0), ry + 3, X(s.t0), ry + row_h - 3, s.color, 1.5);
  }
  cv.outline(left, top, left + pw, top + ph, kInk, 1);
  double ly = top;
  for (const auto& k : legend) {
    cv.rect(left + pw + 14, ly + 2, left + pw + 30, ly + 12, k.color);
    cv.text(left + pw + 36, ly - 1, k.label, kTickPx, kInk);
    ly += 16;
  }
  cv.text(left + pw / 2, top + ph + 26, x_label, kLabelPx, kInk, Align::kCenter);
  return cv.finish();
}

}  // namespace helimap::render

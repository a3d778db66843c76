// Pictures of maps, drawn with cairo (anti-aliased lines and shapes) and pango
// (text): top-down views and horizontal slices with flight paths, building
// outlines, a legend, a scale bar and a north arrow; map differences; the
// local window; charts, histograms and timelines. A Picture is drawn once and
// written as PNG, SVG or PDF (by the file's extension); map contents are
// rasters at the picture's resolution, everything else is vectors. North is
// up, east to the right.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/core/world.hpp"
#include "helimap/io/colour.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace helimap::render {

using io::ramp;
using io::Rgb;

class Picture {
 public:
  struct Impl;
  explicit Picture(std::shared_ptr<const Impl> impl);
  [[nodiscard]] int width() const;
  [[nodiscard]] int height() const;
  // PNG, SVG or PDF by the extension (.png, .svg, .pdf), written atomically
  // (a crash leaves the old file or none). Throws std::runtime_error naming
  // the file (an unknown extension, a file that cannot be written).
  void write(const std::string& path) const;
  [[nodiscard]] std::string encode(const std::string& format) const;  // "png", "svg" or "pdf"
  // The picture as RGB pixels, row-major, width() x height() (animations, tests).
  [[nodiscard]] std::vector<uint8_t> rgb() const;
  // a and b side by side (a on the left), on white.
  static Picture beside(const Picture& a, const Picture& b);
  [[nodiscard]] const Impl& impl() const { return *impl_; }

 private:
  std::shared_ptr<const Impl> impl_;
};

struct Path {
  std::string label;
  Rgb color;
  std::vector<core::Vec3> points;  // NED
};

struct RenderOptions {
  core::Box region{core::Vec3(-70, -70, -40), core::Vec3(70, 70, 1)};  // x/y extent; z range of the view
  double px_per_m = 6.0;
  std::string title;
  const core::World* world = nullptr;  // draws the true building outlines
  std::vector<Path> paths;
  int32_t occupied_threshold = 0;
  // the height (m above ground) the colour ramp tops out at; 0: from the region
  double ramp_top_m = 0;
};

// Top-down view: per column, the highest occupied leaf coloured by height
// above ground; free in light grey; unknown in dark slate. A slice: give a
// thin z range in region.
Picture renderTopDown(const core::KdTree& map, const RenderOptions& opt);
// Cells whose occupancy class (occupied / free / unknown) differs between a
// and b: red = occupied only in b, blue = occupied only in a, yellow = other
// changes. Returns the counts too.
struct DiffCounts {
  size_t only_a_occupied = 0, only_b_occupied = 0, other = 0, same = 0;
};
Picture renderDiff(const core::KdTree& a, const core::KdTree& b, const RenderOptions& opt, DiffCounts& counts);

// Classified cells seen from above (an accuracy picture: found, ghost,
// missed). Per pixel the class of the highest priority drawn there wins; the
// legend lists the classes with their counts.
struct BoxClass {
  std::string label;  // e.g. "ghost"
  Rgb color;
  int priority = 0;  // higher wins where cells overlap in the view
};
struct ClassifiedBox {
  core::Box box;
  uint8_t cls;  // index into the classes
};
Picture renderClasses(const std::vector<ClassifiedBox>& boxes, const std::vector<BoxClass>& classes,
                      const RenderOptions& opt);

// The local map's window (thesis Figures 8-5 to 8-11): the grid's columns,
// occupied cells by height, free, unknown, and the sensor's position.
Picture renderLocalWindow(const core::WindowFrame& frame, const std::string& title, int px_per_cell = 6);

// A line chart: stacked panels sharing the x axis, each with one or more
// series (a legend where there are several); axes with labelled ticks. NaN
// values leave gaps; series shorter than x are drawn as far as they go.
// Throws std::invalid_argument for no panels, an empty panel or fewer than
// 2 points.
struct ChartSeries {
  std::string label;  // e.g. "global map (MB)"
  std::vector<double> y;
  Rgb color{31, 119, 180};
};
struct ChartPanel {
  std::string y_label;  // "" : the single series' label
  std::vector<ChartSeries> series;
};
Picture renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                    const std::vector<ChartPanel>& panels, int width = 900, int panel_height = 220);
// One panel per series.
Picture renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                    const std::vector<ChartSeries>& series, int width = 900, int panel_height = 220);

// A histogram: bins labelled below (e.g. upper edges "1 ms", "2 ms"), one
// bar per series in each bin, side by side. `y` of each series has one
// value per bin. Throws std::invalid_argument for no bins or series, or a
// series of another length.
Picture renderHistogram(const std::string& title, const std::string& x_label, const std::string& y_label,
                        const std::vector<std::string>& bins, const std::vector<ChartSeries>& series, int width = 900,
                        int height = 360);

// A timeline: one row per label, spans [t0, t1) drawn as bars on it, point
// events (t0 == t1) as ticks. Throws std::invalid_argument for no rows, a
// span on a row that does not exist, or t1 < t0.
struct Span {
  size_t row = 0;
  double t0 = 0, t1 = 0;
  Rgb color{31, 119, 180};
};
struct SpanKind {  // the legend
  std::string label;
  Rgb color;
};
Picture renderTimeline(const std::string& title, const std::string& x_label, const std::vector<std::string>& rows,
                       const std::vector<Span>& spans, const std::vector<SpanKind>& legend, int width = 900);

}  // namespace helimap::render

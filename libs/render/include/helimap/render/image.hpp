// Pictures of maps (PNG through libpng): top-down views and horizontal slices
// with flight paths, building outlines, a legend, a scale bar and a north
// arrow; map differences. North is up, east to the right.
#pragma once

#include "helimap/core/kd_tree.hpp"
#include "helimap/core/window_frame.hpp"
#include "helimap/core/world.hpp"
#include "helimap/io/colour.hpp"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace helimap::render {

using io::ramp;
using io::Rgb;

class Image {
 public:
  Image(int w, int h, Rgb fill = {255, 255, 255}) : w_(w), h_(h), px_(size_t(w) * h * 3) { clear(fill); }
  void clear(Rgb c);
  void set(int x, int y, Rgb c);
  void blend(int x, int y, Rgb c, double a);
  void rect(int x0, int y0, int x1, int y1, Rgb c);  // filled, inclusive-exclusive
  void line(double x0, double y0, double x1, double y1, Rgb c, int width = 1);
  void text(int x, int y, const std::string& s, Rgb c, int scale = 1);
  [[nodiscard]] int width() const { return w_; }
  [[nodiscard]] int height() const { return h_; }
  [[nodiscard]] const std::vector<uint8_t>& pixels() const { return px_; }
  // Throws std::runtime_error naming the file.
  void writePng(const std::string& path) const;

 private:
  int w_, h_;
  std::vector<uint8_t> px_;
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
};

// Top-down view: per column, the highest occupied leaf coloured by height
// above ground; free in light grey; unknown in dark slate. A slice: give a
// thin z range in region.
Image renderTopDown(const core::KdTree& map, const RenderOptions& opt);
// Cells whose occupancy class (occupied / free / unknown) differs between a
// and b: red = occupied only in b, blue = occupied only in a, yellow = other
// changes. Returns the counts too.
struct DiffCounts {
  size_t only_a_occupied = 0, only_b_occupied = 0, other = 0, same = 0;
};
Image renderDiff(const core::KdTree& a, const core::KdTree& b, const RenderOptions& opt, DiffCounts& counts);

// Classified cells seen from above (an accuracy picture: found, ghost,
// missed). Per pixel the class of the highest priority drawn there wins; the
// legend lists the classes with their counts.
struct BoxClass {
  std::string label;  // e.g. "GHOST"
  Rgb color;
  int priority = 0;  // higher wins where cells overlap in the view
};
struct ClassifiedBox {
  core::Box box;
  uint8_t cls;  // index into the classes
};
Image renderClasses(const std::vector<ClassifiedBox>& boxes, const std::vector<BoxClass>& classes,
                    const RenderOptions& opt);

// The local map's window (thesis Figures 8-5 to 8-11): the grid's columns,
// occupied cells by height, free, unknown, and the sensor's position.
Image renderLocalWindow(const core::WindowFrame& frame, const std::string& title, int px_per_cell = 6);

// A line chart: one panel per series, stacked, sharing the x axis; axes with
// five labelled ticks. Series with fewer points than x are drawn as far as
// they go. Throws std::invalid_argument for no series or fewer than 2 points.
struct ChartSeries {
  std::string label;  // e.g. "global map (MB)"
  std::vector<double> y;
  Rgb color{31, 119, 180};
};
Image renderChart(const std::string& title, const std::string& x_label, const std::vector<double>& x,
                  const std::vector<ChartSeries>& series, int width = 900, int panel_height = 220);

}  // namespace helimap::render

// The pictures (libs/render): what a map picture shows where, the three
// output formats, text as text, anti-aliasing, charts, and the animated GIF
// read back pixel by pixel.
#include "helimap/render/animation.hpp"
#include "helimap/render/image.hpp"

#include <catch2/catch.hpp>

#include <unistd.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <set>
#include <sstream>

using namespace helimap;
namespace fs = std::filesystem;

namespace {
struct Px {
  int r, g, b;
  bool operator==(const Px&) const = default;
};
std::ostream& operator<<(std::ostream& o, const Px& p) {
  return o << "(" << p.r << "," << p.g << "," << p.b << ")";
}
Px at(const std::vector<uint8_t>& rgb, int w, int x, int y) {
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)) * 3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}
Px px(render::Rgb c) {
  return {c.r, c.g, c.b};
}

// A 40 m x 40 m map: free everywhere below 10 m, one occupied block (N 5..10, E -10..-5, 0..7.5 m up);
// all on the tree's lattice (cells of 0.625 m), so the leaves are the boxes' edges.
core::KdTree sampleMap() {
  core::KdTreeOptions o;
  o.initial_box = core::Box{core::Vec3(-20, -20, -20), core::Vec3(20, 20, 0)};
  o.min_cell_size_m = 0.5;
  core::KdTree t(o);
  REQUIRE(t.addBox(core::Box{core::Vec3(-20, -20, -10), core::Vec3(20, 20, 0)}, -5));
  REQUIRE(t.addBox(core::Box{core::Vec3(5, -10, -7.5), core::Vec3(10, -5, 0)}, 40));
  return t;
}

render::RenderOptions sampleView() {
  render::RenderOptions o;
  o.region = core::Box{core::Vec3(-20, -20, -1000), core::Vec3(20, 20, 1000)};
  o.px_per_m = 10;
  o.title = "sample map";
  o.ramp_top_m = 16;
  return o;
}
}  // namespace

TEST_CASE("render: a top-down picture shows occupied by height, free and unknown where the map has them",
          "[unit][render]") {
  const auto t = sampleMap();
  auto o = sampleView();
  const auto pic = render::renderTopDown(t, o);
  const auto rgb = pic.rgb();
  const int w = pic.width();
  // the map's pixel (col, row) of a point: 56 px left margin, 48 px top margin (the layout's)
  auto mapPx = [&](double north, double east) {
    return at(rgb, w, 56 + static_cast<int>((east + 20) * 10), 48 + static_cast<int>((20 - north) * 10));
  };
  CHECK(mapPx(7.5, -7.5) == px(render::ramp(7.5 / 16.0)));  // the block's top: 7.5 m of 16
  CHECK(mapPx(-10, 10) == px({214, 218, 224}));             // free
  CHECK(pic.width() == 400 + 56 + 230);
  CHECK(pic.height() == 400 + 48 + 48);
  // a slice above the block sees none of it: free (the free box reaches 10 m up)
  o.region.lo.z() = -9.5;
  o.region.hi.z() = -8.5;
  const auto slice = render::renderTopDown(t, o).rgb();
  CHECK(at(slice, w, 56 + 125, 48 + 125) == px({214, 218, 224}));
  // an empty map is unknown everywhere
  core::KdTreeOptions eo;
  eo.initial_box = core::Box{core::Vec3(-20, -20, -20), core::Vec3(20, 20, 0)};
  const auto empty = render::renderTopDown(core::KdTree(eo), sampleView()).rgb();
  CHECK(at(empty, w, 56 + 200, 48 + 300) == px({58, 64, 76}));
}

TEST_CASE("render: pictures are written as PNG, SVG and PDF, with text as glyphs of a real font", "[unit][render]") {
  auto o = sampleView();
  o.paths.push_back({"heli 1", {230, 30, 120}, {core::Vec3(-15, -15, -5), core::Vec3(15, 12, -5)}});
  const auto pic = render::renderTopDown(sampleMap(), o);
  const std::string png = pic.encode("png"), svg = pic.encode("svg"), pdf = pic.encode("pdf");
  CHECK(png.rfind("\x89PNG\r\n\x1a\n", 0) == 0);
  CHECK(svg.find("<svg") != std::string::npos);
  CHECK(svg.find("width=\"686px\"") != std::string::npos);  // pixels, as the PNG
  // cairo writes text as glyph outlines (symbols) and the map as one embedded image
  CHECK(svg.find("id=\"glyph") != std::string::npos);
  CHECK(svg.find("<image") != std::string::npos);
  CHECK(pdf.rfind("%PDF-", 0) == 0);
  CHECK(pdf.find("DejaVuSans") != std::string::npos);  // the font is embedded: text stays text
  // the vector formats are resolution-free: the flight path is a stroke, not pixels
  CHECK(svg.find("stroke-width:2") != std::string::npos);

  const fs::path dir = fs::temp_directory_path() / ("helimap_render_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  for (const char* ext : {"png", "svg", "pdf"}) {
    const fs::path f = dir / (std::string("a.") + ext);
    pic.write(f.string());
    std::ifstream in(f, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    // (SVG and PDF carry ids and dates that differ from one encoding to the next)
    const std::string again = pic.encode(ext);
    CHECK(ss.str().substr(0, 40) == again.substr(0, 40));
    CHECK(std::abs(static_cast<double>(ss.str().size()) - static_cast<double>(again.size())) < 64);
  }
  // an unknown format or a place that cannot be written: an error naming the file, nothing left behind
  CHECK_THROWS_WITH(pic.write((dir / "a.bmp").string()), Catch::Matchers::Contains("a.bmp"));
  CHECK(!fs::exists(dir / "a.bmp"));
  CHECK_THROWS_WITH(pic.write((dir / "a.png" / "b.png").string()), Catch::Matchers::Contains("b.png"));  // under a file
  fs::remove_all(dir);
}

TEST_CASE("render: lines and text are anti-aliased, the map's cells are not", "[unit][render]") {
  auto o = sampleView();
  const auto plain = render::renderTopDown(sampleMap(), o).rgb();
  o.paths.push_back({"diagonal", {230, 30, 120}, {core::Vec3(-15, -15, -5), core::Vec3(15, 12, -5)}});
  const auto pic = render::renderTopDown(sampleMap(), o);
  const auto rgb = pic.rgb();
  const int w = pic.width();
  // inside the map, the pixels the path changed: its colour where it covers them whole, and blends of it
  // with what lies beneath at its edges (no blends: a jagged line)
  size_t full = 0, blended = 0;
  for (int y = 48; y < 48 + 400; ++y)
    for (int x = 56 + 60; x < 56 + 400; ++x) {
      const Px a = at(plain, w, x, y), b = at(rgb, w, x, y);
      if (a == b) continue;
      if (b == Px{230, 30, 120})
        ++full;
      else
        ++blended;
    }
  CHECK(full > 200);     // ~420 px of path, 2 px wide
  CHECK(blended > 400);  // both edges of it
  // the block's edge (E -10 .. -5 at 10 px/m) is sharp: the pixel columns each side are pure colours
  const int row = 48 + static_cast<int>((20 - 7.5) * 10);
  CHECK(at(rgb, w, 56 + 100 - 1, row) == px({214, 218, 224}));
  CHECK(at(rgb, w, 56 + 100, row) == px(render::ramp(7.5 / 16.0)));
  // text: the legend's words leave grey levels between ink and paper
  std::set<int> greys;
  for (int x = 56 + 400 + 18; x < w; ++x)
    for (int y = 48; y < 48 + 30; ++y) {
      const Px p = at(rgb, w, x, y);
      if (p.r == p.g && p.g == p.b) greys.insert(p.r);
    }
  CHECK(greys.size() > 8);
}

TEST_CASE("render: beside puts two pictures side by side", "[unit][render]") {
  const auto a = render::renderTopDown(sampleMap(), sampleView());
  core::WindowFrame f;
  f.cell_size_m = 0.5;
  f.dims = {10, 12, 4};
  f.cells.assign(10 * 12 * 4, 0);
  f.cells[(static_cast<size_t>(9) * 12 + 0) * 4 + 1] = 5;    // x 9 (north-most), y 0 (west-most), z 1: occupied
  f.cells[(static_cast<size_t>(0) * 12 + 11) * 4 + 0] = -3;  // x 0, y 11: free
  f.sensor_offset = core::Vec3(2.5, 3, 1);
  const auto b = render::renderLocalWindow(f, "window", 10);
  const auto both = render::Picture::beside(a, b);
  CHECK(both.width() == a.width() + b.width());
  CHECK(both.height() == std::max(a.height(), b.height()));
  const auto rgb = both.rgb(), ra = a.rgb(), rb = b.rgb();
  CHECK(at(rgb, both.width(), 100, 100) == at(ra, a.width(), 100, 100));
  CHECK(at(rgb, both.width(), a.width() + 56 + 5, 48 + 5) == at(rb, b.width(), 56 + 5, 48 + 5));
  // the window: the north-west cell occupied (at the ramp's bottom: 0.5 m below the origin, which is 0),
  // the south-east cell free, the rest unknown
  CHECK(at(rb, b.width(), 56 + 5, 48 + 5) == px(render::ramp(0.0)));
  CHECK(at(rb, b.width(), 56 + 115, 48 + 95) == px({214, 218, 224}));
  CHECK(at(rb, b.width(), 56 + 55, 48 + 45) == px({58, 64, 76}));
}

TEST_CASE("render: charts, histograms and timelines draw their data and refuse bad input", "[unit][render]") {
  const std::vector<double> x{0, 1, 2, 3, 4};
  render::ChartSeries s{"load", {0, 10, 20, 30, 40}, {214, 39, 40}};
  const auto chart = render::renderChart("c", "t (s)", x, std::vector<render::ChartSeries>{s}, 600, 200);
  const auto crgb = chart.rgb();
  size_t red = 0;
  for (size_t i = 0; i + 2 < crgb.size(); i += 3) red += crgb[i] == 214 && crgb[i + 1] == 39 && crgb[i + 2] == 40;
  CHECK(red > 100);  // the line (and the panel's label)
  CHECK_THROWS_AS(render::renderChart("c", "t", {0}, std::vector<render::ChartSeries>{s}), std::invalid_argument);
  CHECK_THROWS_AS(render::renderChart("c", "t", {0, NAN}, std::vector<render::ChartSeries>{s}), std::invalid_argument);
  CHECK_THROWS_AS(render::renderChart("c", "t", x, std::vector<render::ChartPanel>{{"empty", {}}}),
                  std::invalid_argument);
  // a NaN gap and several series in one panel draw
  render::ChartSeries g{"gap", {1, NAN, 3, 4, NAN}, {44, 160, 44}};
  CHECK_NOTHROW(render::renderChart("c", "t", x, std::vector<render::ChartPanel>{{"two", {s, g}}}));

  // a histogram: the taller bar fills more pixels of its colour than the shorter
  render::ChartSeries h{"heli 1", {10, 40}, {31, 119, 180}};
  const auto hist = render::renderHistogram("h", "ms", "samples", {"1", "2"}, {h}, 400, 300);
  const auto hrgb = hist.rgb();
  size_t left = 0, right = 0;
  for (int y = 0; y < hist.height(); ++y)
    for (int xx = 0; xx < hist.width(); ++xx)
      if (at(hrgb, hist.width(), xx, y) == px({31, 119, 180})) (xx < 84 + (400 - 84 - 30) / 2 ? left : right)++;
  CHECK(right > 3 * left);
  CHECK(left > 0);
  CHECK_THROWS_AS(render::renderHistogram("h", "", "", {"1"}, {h}), std::invalid_argument);
  CHECK_THROWS_AS(render::renderHistogram("h", "", "", {}, {}), std::invalid_argument);
  h.y = {1, -1};
  CHECK_THROWS_AS(render::renderHistogram("h", "", "", {"1", "2"}, {h}), std::invalid_argument);

  // a timeline: the span's row is coloured over its time and only there
  const std::vector<render::Span> spans{
      {1, 2.0, 6.0, {214, 39, 40}}, {0, 0.0, 0.0, {31, 119, 180}}, {0, 10, 10, {31, 119, 180}}};
  const auto tl = render::renderTimeline("t", "s", {"a", "b"}, spans, {}, 500);
  const auto trgb = tl.rgb();
  // x axis 0..10 over 84..470; row 1 spans y 50+26..50+52
  auto X = [](double v) { return 84 + static_cast<int>(v / 10.0 * (500 - 84 - 30)); };
  CHECK(at(trgb, tl.width(), X(4), 50 + 26 + 13) == px({214, 39, 40}));
  CHECK(at(trgb, tl.width(), X(8), 50 + 26 + 13) != px({214, 39, 40}));
  CHECK(at(trgb, tl.width(), X(4), 50 + 13) != px({214, 39, 40}));
  CHECK_THROWS_AS(render::renderTimeline("t", "s", {"a"}, {{3, 0, 1, {}}}, {}), std::invalid_argument);
  CHECK_THROWS_AS(render::renderTimeline("t", "s", {"a"}, {{0, 2, 1, {}}}, {}), std::invalid_argument);
  CHECK_THROWS_AS(render::renderTimeline("t", "s", {}, {}, {}), std::invalid_argument);
}

TEST_CASE("render: an animated GIF holds every frame, its delays and the loop, close to the pictures' pixels",
          "[unit][render][gif]") {
  auto o = sampleView();
  std::vector<render::Picture> frames;
  for (int k = 0; k < 3; ++k) {
    o.title = "frame " + std::to_string(k);
    o.ramp_top_m = 8.0 + 8.0 * k;  // the block changes colour from frame to frame
    frames.push_back(render::renderTopDown(sampleMap(), o));
  }
  // a smaller last frame is placed top-left, on white
  core::WindowFrame f;
  f.cell_size_m = 0.5;
  f.dims = {8, 8, 2};
  f.cells.assign(8 * 8 * 2, -1);
  frames.push_back(render::renderLocalWindow(f, "small", 6));
  const auto bytes = render::encodeGif(frames, {0.25, 1.5, true});
  REQUIRE(bytes.size() > 100);
  CHECK(std::string(bytes.begin(), bytes.begin() + 6) == "GIF89a");
  const auto g = render::decodeGif(bytes);
  CHECK(g.width == frames[0].width());
  CHECK(g.height == frames[0].height());
  CHECK(g.loops);
  REQUIRE(g.frames_rgb.size() == 4);
  CHECK(g.delays_cs == std::vector<int>{25, 25, 25, 150});
  for (size_t k = 0; k < 3; ++k) {
    const auto want = frames[k].rgb();
    double err = 0;
    for (size_t i = 0; i < want.size(); ++i) err += std::abs(int(want[i]) - int(g.frames_rgb[k][i]));
    CHECK(err / static_cast<double>(want.size()) < 2.0);  // 256 colours per frame: small quantization error
    // the block's colour is what the frame drew, to within the quantization
    const Px p = at(g.frames_rgb[k], g.width, 56 + 125, 48 + 125),
             q = px(render::ramp(7.5 / (8.0 + 8.0 * static_cast<double>(k))));
    CHECK(std::abs(p.r - q.r) + std::abs(p.g - q.g) + std::abs(p.b - q.b) <= 6);
    CHECK(at(g.frames_rgb[k], g.width, 3, 3) == Px{255, 255, 255});  // paper stays white
  }
  // outside the small frame: white
  CHECK(at(g.frames_rgb[3], g.width, g.width - 2, g.height - 2) == Px{255, 255, 255});
  CHECK_THROWS_AS(render::encodeGif({}), std::invalid_argument);
  CHECK_THROWS(render::decodeGif(std::vector<uint8_t>{'G', 'I', 'F', '8', '9', 'a', 0, 0}));
}

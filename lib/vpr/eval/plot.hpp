// Figures of PR curves and parameter sweeps. The layout (axes, ticks, labels, title, legend, lines,
// markers, colours) is computed once, by line_chart(), into a list of drawing primitives; the list is
// rendered either to SVG text or to a PNG image (OpenCV), so both files show the same figure.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace vpr::eval {

struct Series {
  std::string label;
  std::vector<std::pair<double, double>> points;  // (x, y)
};

// ---- the figure model: primitives in figure pixels, origin at the top left, y downwards ----------

struct Colour {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Colour&) const = default;
};

struct LinePrim {
  double x1 = 0, y1 = 0, x2 = 0, y2 = 0;
  Colour colour;
  double width = 1;
};

// An axis-aligned rectangle, filled and/or outlined.
struct RectPrim {
  double x = 0, y = 0, w = 0, h = 0;
  std::optional<Colour> fill;
  std::optional<Colour> stroke;
};

struct PolylinePrim {
  std::vector<std::pair<double, double>> points;
  Colour colour;
  double width = 1;
};

// A filled disc (a data marker).
struct CirclePrim {
  double cx = 0, cy = 0, r = 0;
  Colour fill;
};

enum class Anchor { kStart, kMiddle, kEnd };

// Text whose baseline starts at, is centred on, or ends at (x, y); `vertical` turns it a quarter
// anticlockwise about (x, y) (reads bottom to top, as a y-axis label).
struct TextPrim {
  double x = 0, y = 0;
  std::string text;
  double size = 12;  // font size in pixels (the em)
  Anchor anchor = Anchor::kStart;
  bool vertical = false;
  Colour colour;
};

using Primitive = std::variant<RectPrim, LinePrim, PolylinePrim, CirclePrim, TextPrim>;

struct Figure {
  double width = 0, height = 0;
  std::vector<Primitive> items;  // painted in order
};

// The colour of the i-th series (a fixed palette, repeating).
Colour series_colour(std::size_t i);

// A line chart: frame, grid and 6 ticks per axis with labels, axis labels, a legend right of the
// plot and a title; x and y ranges from the data (y from at most 0), or 0..1 with `unit_square`
// (PR curves). Without `unit_square` every point also gets a marker.
Figure line_chart(const std::vector<Series>& series, const std::string& title, const std::string& x_label,
                  const std::string& y_label, bool unit_square);

// SVG 1.1 text of the figure.
std::string render_svg(const Figure& figure);
// PNG bytes of the figure: 8-bit RGB, `scale` pixels per figure pixel, anti-aliased lines, Hershey
// fonts (ASCII; other bytes are drawn as '?'). Throws IoError if encoding fails.
std::vector<std::uint8_t> render_png(const Figure& figure, double scale = 2.0);

enum class PlotFormat { kSvg, kPng };
// The format a plot file's name asks for: .svg or .png (any case); nullopt for anything else.
std::optional<PlotFormat> plot_format(const std::string& path);
// The figure as the bytes of a file of that format.
std::string render(const Figure& figure, PlotFormat format);

// render_svg(line_chart(...)).
std::string svg_plot(const std::vector<Series>& series, const std::string& title, const std::string& x_label,
                     const std::string& y_label, bool unit_square);

}  // namespace vpr::eval

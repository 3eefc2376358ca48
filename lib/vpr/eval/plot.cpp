// The figure model, its layout (line_chart) and its two renderers (SVG text, PNG through OpenCV).
#include <vpr/eval/plot.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>

#include <vpr/core/error.hpp>
#include <vpr/eval/plot_png.hpp>
#include <vpr/image/module.hpp>

namespace vpr::eval {

namespace {

const Colour kBlack{0, 0, 0};
const Colour kWhite{255, 255, 255};
const Colour kGrid{0xdd, 0xdd, 0xdd};

// ---- SVG ----------------------------------------------------------------------------------------

std::string xml(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  }
  return o;
}

// Only called with the literal formats below.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wformat-nonliteral"
std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}
#pragma GCC diagnostic pop

std::string svg_colour(const Colour& c) {
  if (c == kBlack) return "black";
  if (c == kWhite) return "white";
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", c.r, c.g, c.b);
  return buf;
}

std::string svg_width(double w) { return w == 1 ? std::string() : fmt(" stroke-width=\"%g\"", w); }

struct SvgWriter {
  std::string& o;
  void operator()(const RectPrim& p) const {
    o += fmt("<rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\"", p.x, p.y, p.w, p.h);
    o += " fill=\"" + (p.fill ? svg_colour(*p.fill) : std::string("none")) + "\"";
    if (p.stroke) o += " stroke=\"" + svg_colour(*p.stroke) + "\"";
    o += "/>\n";
  }
  void operator()(const LinePrim& p) const {
    o += fmt("<line x1=\"%g\" y1=\"%g\" x2=\"%g\" y2=\"%g\"", p.x1, p.y1, p.x2, p.y2) + svg_width(p.width) +
         " stroke=\"" + svg_colour(p.colour) + "\"/>\n";
  }
  void operator()(const PolylinePrim& p) const {
    std::string pts;
    for (const auto& [x, y] : p.points) pts += fmt("%.2f,%.2f ", x, y);
    o += "<polyline fill=\"none\"" + svg_width(p.width) + " stroke=\"" + svg_colour(p.colour) + "\" points=\"" + pts +
         "\"/>\n";
  }
  void operator()(const CirclePrim& p) const {
    o += fmt("<circle cx=\"%.2f\" cy=\"%.2f\" r=\"%g\"", p.cx, p.cy, p.r) + " fill=\"" + svg_colour(p.fill) + "\"/>\n";
  }
  void operator()(const TextPrim& p) const {
    o += fmt("<text x=\"%g\" y=\"%g\"", p.x, p.y);
    if (p.anchor == Anchor::kMiddle) o += " text-anchor=\"middle\"";
    if (p.anchor == Anchor::kEnd) o += " text-anchor=\"end\"";
    o += fmt(" font-size=\"%g\"", p.size);
    if (!(p.colour == kBlack)) o += " fill=\"" + svg_colour(p.colour) + "\"";
    if (p.vertical) o += fmt(" transform=\"rotate(-90 %g %g)\"", p.x, p.y);
    o += '>';
    o += xml(p.text);
    o += "</text>\n";
  }
};

}  // namespace

Colour series_colour(std::size_t i) {
  static const Colour palette[] = {{0x1f, 0x77, 0xb4}, {0xd6, 0x27, 0x28}, {0x2c, 0xa0, 0x2c}, {0xff, 0x7f, 0x0e},
                                   {0x94, 0x67, 0xbd}, {0x8c, 0x56, 0x4b}, {0xe3, 0x77, 0xc2}, {0x17, 0xbe, 0xcf}};
  return palette[i % (sizeof palette / sizeof *palette)];
}

Figure line_chart(const std::vector<Series>& series, const std::string& title, const std::string& x_label,
                  const std::string& y_label, bool unit_square) {
  const double W = 720, H = 540, L = 80, R = 200, T = 50, B = 70;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (!unit_square) {
    x0 = y0 = std::numeric_limits<double>::infinity();
    x1 = y1 = -std::numeric_limits<double>::infinity();
    for (const auto& s : series)
      for (const auto& [x, y] : s.points) {
        x0 = std::min(x0, x);
        x1 = std::max(x1, x);
        y0 = std::min(y0, y);
        y1 = std::max(y1, y);
      }
    if (!std::isfinite(x0)) {
      x0 = 0;
      x1 = 1;
      y0 = 0;
      y1 = 1;
    }
    if (x1 - x0 < 1e-12) {
      x0 -= 0.5;
      x1 += 0.5;
    }
    y0 = std::min(y0, 0.0);
    if (y1 - y0 < 1e-12) y1 = y0 + 1;
  }
  const double pw = W - L - R, ph = H - T - B;
  auto px = [&](double x) { return L + (x - x0) / (x1 - x0) * pw; };
  auto py = [&](double y) { return T + ph - (y - y0) / (y1 - y0) * ph; };
  auto tick = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return std::string(buf);
  };

  Figure f;
  f.width = W;
  f.height = H;
  auto& it = f.items;
  it.push_back(RectPrim{0, 0, W, H, kWhite, std::nullopt});
  it.push_back(TextPrim{L + pw / 2, 30, title, 16, Anchor::kMiddle, false, kBlack});
  it.push_back(RectPrim{L, T, pw, ph, std::nullopt, kBlack});
  for (int i = 0; i <= 5; ++i) {
    const double xv = x0 + (x1 - x0) * i / 5, yv = y0 + (y1 - y0) * i / 5;
    it.push_back(LinePrim{px(xv), T, px(xv), T + ph, kGrid, 1});
    it.push_back(LinePrim{L, py(yv), L + pw, py(yv), kGrid, 1});
    it.push_back(TextPrim{px(xv), T + ph + 18, tick(xv), 12, Anchor::kMiddle, false, kBlack});
    it.push_back(TextPrim{L - 6, py(yv) + 4, tick(yv), 12, Anchor::kEnd, false, kBlack});
  }
  // The grid is painted over the frame's edges: draw the frame again on top.
  it.push_back(RectPrim{L, T, pw, ph, std::nullopt, kBlack});
  it.push_back(TextPrim{L + pw / 2, H - 25, x_label, 14, Anchor::kMiddle, false, kBlack});
  it.push_back(TextPrim{20, T + ph / 2, y_label, 14, Anchor::kMiddle, true, kBlack});
  for (std::size_t i = 0; i < series.size(); ++i) {
    const Colour c = series_colour(i);
    PolylinePrim line{{}, c, 2};
    for (const auto& [x, y] : series[i].points) line.points.emplace_back(px(x), py(y));
    it.push_back(std::move(line));
    if (!unit_square)
      for (const auto& [x, y] : series[i].points) it.push_back(CirclePrim{px(x), py(y), 3, c});
    const double ly = T + 12 + 20 * static_cast<double>(i);
    it.push_back(LinePrim{L + pw + 12, ly, L + pw + 36, ly, c, 3});
    it.push_back(TextPrim{L + pw + 42, ly + 4, series[i].label, 12, Anchor::kStart, false, kBlack});
  }
  return f;
}

std::string render_svg(const Figure& figure) {
  std::string o = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  o +=
      fmt("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%g\" height=\"%g\" viewBox=\"0 0 %g %g\" "
          "font-family=\"sans-serif\">\n",
          figure.width, figure.height, figure.width, figure.height);
  const SvgWriter w{o};
  for (const auto& p : figure.items) std::visit(w, p);
  o += "</svg>\n";
  return o;
}

std::vector<std::uint8_t> render_png(const Figure& figure, double scale) {
  if (!(scale > 0) || figure.width * scale > 20000 || figure.height * scale > 20000)
    throw UsageError("render_png: bad scale");
  // The PNG renderer (plot_png.cpp) is a module loaded on first use: vpr-evaluate without PNG output
  // loads no OpenCV library (lib/vpr/image/module.hpp).
  static const auto entry =
      reinterpret_cast<PlotPngEntry>(image::module_symbol(VPR_PLOTPNG_FILE, "vpr_plot_png", "VPR_PLOTPNG"));
  std::vector<std::uint8_t> out;
  char err[512];
  if (entry(&figure, scale, &out, err, sizeof err) != 0) throw IoError(std::string("PNG plot: ") + err);
  return out;
}

std::optional<PlotFormat> plot_format(const std::string& path) {
  const auto dot = path.rfind('.');
  const auto slash = path.rfind('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash) || dot + 1 == path.size())
    return std::nullopt;
  std::string ext = path.substr(dot + 1);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == "svg") return PlotFormat::kSvg;
  if (ext == "png") return PlotFormat::kPng;
  return std::nullopt;
}

std::string render(const Figure& figure, PlotFormat format) {
  if (format == PlotFormat::kSvg) return render_svg(figure);
  const auto bytes = render_png(figure);
  return {bytes.begin(), bytes.end()};
}

std::string svg_plot(const std::vector<Series>& series, const std::string& title, const std::string& x_label,
                     const std::string& y_label, bool unit_square) {
  return render_svg(line_chart(series, title, x_label, y_label, unit_square));
}

}  // namespace vpr::eval

// The PNG plot renderer (plot_png.hpp): OpenCV's drawing functions over the primitives of a Figure,
// in a module of its own so that only a run that writes a PNG plot loads OpenCV.
#include <vpr/eval/plot_png.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <variant>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <vpr/eval/plot.hpp>
#include <vpr/image/mat.hpp>

namespace vpr::eval {
namespace {

// ---- PNG ----------------------------------------------------------------------------------------

constexpr int kShift = 4;  // sub-pixel bits of OpenCV's drawing coordinates
constexpr double kOne = 1 << kShift;

cv::Scalar bgr(const Colour& c) {
  return {static_cast<double>(c.b), static_cast<double>(c.g), static_cast<double>(c.r)};
}

struct PngWriter {
  cv::Mat& img;
  double s;  // output pixels per figure pixel

  cv::Point at(double x, double y) const {
    return {static_cast<int>(std::lround(x * s * kOne)), static_cast<int>(std::lround(y * s * kOne))};
  }
  int thick(double w) const { return std::max(1, static_cast<int>(std::lround(w * s))); }

  void operator()(const RectPrim& p) const {
    const cv::Point a = at(p.x, p.y), b = at(p.x + p.w, p.y + p.h);
    if (p.fill) cv::rectangle(img, a, b, bgr(*p.fill), cv::FILLED, cv::LINE_8, kShift);
    if (p.stroke) cv::rectangle(img, a, b, bgr(*p.stroke), thick(1), cv::LINE_AA, kShift);
  }
  void operator()(const LinePrim& p) const {
    cv::line(img, at(p.x1, p.y1), at(p.x2, p.y2), bgr(p.colour), thick(p.width), cv::LINE_AA, kShift);
  }
  void operator()(const PolylinePrim& p) const {
    if (p.points.empty()) return;
    std::vector<cv::Point> pts;
    pts.reserve(p.points.size());
    for (const auto& [x, y] : p.points) pts.push_back(at(x, y));
    if (pts.size() == 1) pts.push_back(pts[0]);
    cv::polylines(img, pts, false, bgr(p.colour), thick(p.width), cv::LINE_AA, kShift);
  }
  void operator()(const CirclePrim& p) const {
    cv::circle(img, at(p.cx, p.cy), static_cast<int>(std::lround(p.r * s * kOne)), bgr(p.fill), cv::FILLED, cv::LINE_AA,
               kShift);
  }
  void operator()(const TextPrim& p) const {
    std::string text = p.text;
    for (char& c : text)
      if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
    if (text.empty()) return;
    const int face = cv::FONT_HERSHEY_SIMPLEX;
    // Hershey glyphs are drawn at about 0.7 of the em of an SVG font of the same size.
    const int thickness = p.size * s >= 30 ? 2 : 1;
    const double fs = cv::getFontScaleFromHeight(face, static_cast<int>(std::lround(p.size * s * 0.72)), thickness);
    int baseline = 0;
    const cv::Size ts = cv::getTextSize(text, face, fs, thickness, &baseline);
    const double shift = p.anchor == Anchor::kStart ? 0 : p.anchor == Anchor::kMiddle ? ts.width / 2.0 : ts.width;
    const int pad = thickness + 1;
    if (!p.vertical) {
      const cv::Point org(static_cast<int>(std::lround(p.x * s - shift)), static_cast<int>(std::lround(p.y * s)));
      cv::putText(img, text, org, face, fs, bgr(p.colour), thickness, cv::LINE_AA);
      return;
    }
    // Draw horizontally into a white patch, turn it a quarter anticlockwise, and darken the figure
    // with it (min), so that what lies under the patch's white stays.
    cv::Mat patch(ts.height + baseline + 2 * pad, ts.width + 2 * pad, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(patch, text, cv::Point(pad, pad + ts.height), face, fs, bgr(p.colour), thickness, cv::LINE_AA);
    cv::Mat turned;
    cv::rotate(patch, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
    // The patch's baseline row (pad + height) becomes that column; its column u becomes row width-1-u.
    const int left = static_cast<int>(std::lround(p.x * s)) - (pad + ts.height);
    const int top = static_cast<int>(std::lround(p.y * s + shift)) - (turned.rows - 1 - pad);
    const cv::Rect want(left, top, turned.cols, turned.rows);
    const cv::Rect clip = want & cv::Rect(0, 0, img.cols, img.rows);
    if (clip.empty()) return;
    cv::Mat dst = img(clip);
    cv::min(dst, turned(cv::Rect(clip.x - left, clip.y - top, clip.width, clip.height)), dst);
  }
};

}  // namespace
}  // namespace vpr::eval

extern "C" __attribute__((visibility("default"))) int vpr_plot_png(const void* figure_ptr, double scale, void* out,
                                                                   char* err, std::size_t err_size) {
  using namespace vpr::eval;
  try {
    const Figure& figure = *static_cast<const Figure*>(figure_ptr);
    const int w = std::max(1, static_cast<int>(std::lround(figure.width * scale)));
    const int h = std::max(1, static_cast<int>(std::lround(figure.height * scale)));
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
    const PngWriter pw{img, scale};
    for (const auto& p : figure.items) std::visit(pw, p);
    *static_cast<std::vector<std::uint8_t>*>(out) = vpr::image::encode_png(img);
    return 0;
  } catch (const std::exception& e) {
    if (err_size) std::snprintf(err, err_size, "%s", e.what());
    return 1;
  }
}

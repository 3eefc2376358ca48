// The built-in labeller of vpr::segment (docs/vpr-segment.md): deterministic, in range, and
// consistent across revisits of the same surface.
#include <catch2/catch.hpp>

#include <cstdio>
#include <string>

#include <opencv2/core.hpp>

#include <vpr/core/error.hpp>
#include <vpr/segment/segmenter.hpp>

namespace {

using vpr::segment::BuiltinOptions;
using vpr::segment::make_builtin;

const std::string kCorridor = std::string(VPR_SOURCE_DIR) + "/tests/data/corridor/query/";

double agreement(const cv::Mat& a, const cv::Mat& b) {
  REQUIRE(a.size() == b.size());
  return static_cast<double>(cv::countNonZero(a == b)) / static_cast<double>(a.total());
}

cv::Mat random_image(int w, int h, std::uint64_t seed) {
  cv::Mat img(h, w, CV_8UC3);
  cv::RNG rng(seed);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  return img;
}

}  // namespace

TEST_CASE("built-in labeller: deterministic, same labels from a fresh labeller", "[segment]") {
  const cv::Mat img = vpr::segment::load_color(kCorridor + "0000000.jpg");
  const auto a = make_builtin(BuiltinOptions{});
  const auto b = make_builtin(BuiltinOptions{});
  const cv::Mat la = a->label(img), lb = b->label(img), la2 = a->label(img);
  CHECK(la.type() == CV_8UC1);
  CHECK(la.size() == img.size());
  CHECK(cv::countNonZero(la != lb) == 0);
  CHECK(cv::countNonZero(la != la2) == 0);
}

TEST_CASE("built-in labeller: every label is below the class count", "[segment]") {
  const cv::Mat noise = random_image(97, 61, 7);
  const cv::Mat real = vpr::segment::load_color(kCorridor + "0000003.jpg");
  for (unsigned n : {2u, 3u, 4u, 5u, 7u, 12u, 13u, 64u, 256u}) {
    BuiltinOptions o;
    o.classes = n;
    const auto l = make_builtin(o);
    CHECK(l->classes() == n);
    CHECK(l->class_names().size() == n);
    for (const cv::Mat* img : {&noise, &real}) {
      double lo = 0, hi = 0;
      cv::minMaxLoc(l->label(*img), &lo, &hi);
      CHECK(hi < n);
    }
  }
  for (unsigned bad : {0u, 1u, 257u}) {
    BuiltinOptions o;
    o.classes = bad;
    CHECK_THROWS_AS(make_builtin(o), vpr::UsageError);
  }
}

TEST_CASE("built-in labeller: a two-colour image gives two classes", "[segment]") {
  cv::Mat img(80, 120, CV_8UC3, cv::Scalar(0, 0, 255));       // red (BGR)
  img(cv::Rect(60, 0, 60, 80)).setTo(cv::Scalar(255, 0, 0));  // blue
  const cv::Mat l = make_builtin(BuiltinOptions{})->label(img);
  // 12 classes: 3 grey levels and 3 hue sectors (0-120, 120-240, 240-360 degrees), x 2 textures.
  // Red (Lab hue ~40 degrees) is class 3, blue (~306 degrees) class 5; only the seam is textured.
  const int red = l.at<unsigned char>(40, 10), blue = l.at<unsigned char>(40, 110);
  CHECK(red == 3);
  CHECK(blue == 5);
  const int n_red = cv::countNonZero(l == red), n_blue = cv::countNonZero(l == blue);
  CHECK(static_cast<double>(n_red + n_blue) / static_cast<double>(l.total()) > 0.8);
  CHECK(n_red > 0.4 * static_cast<double>(l.total()));
  CHECK(n_blue > 0.4 * static_cast<double>(l.total()));
  // Two grey levels are two classes too.
  cv::Mat grey(40, 40, CV_8UC3, cv::Scalar(20, 20, 20));
  grey(cv::Rect(20, 0, 20, 40)).setTo(cv::Scalar(230, 230, 230));
  const cv::Mat g = make_builtin(BuiltinOptions{})->label(grey);
  CHECK(g.at<unsigned char>(20, 2) == 0);
  CHECK(g.at<unsigned char>(20, 37) == 2);
}

TEST_CASE("built-in labeller: consistent across revisits (shift, crop, brightness)", "[segment]") {
  const auto labeller = make_builtin(BuiltinOptions{});
  for (const char* name : {"0000000.jpg", "0000005.jpg", "0000010.jpg"}) {
    INFO(name);
    const cv::Mat img = vpr::segment::load_color(kCorridor + name);
    const cv::Mat full = labeller->label(img);
    // The same place seen shifted: a crop that starts 11 columns and 7 rows in.
    const cv::Rect crop(11, 7, img.cols - 25, img.rows - 15);
    const cv::Mat shifted = labeller->label(img(crop).clone());
    const double shift_agree = agreement(full(crop), shifted);
    // The same place under slightly different light (+4% gain, +3 offset).
    cv::Mat brighter;
    img.convertTo(brighter, CV_8UC3, 1.04, 3.0);
    const double light_agree = agreement(full, labeller->label(brighter));
    CAPTURE(shift_agree, light_agree);
    CHECK(shift_agree > 0.95);
    CHECK(light_agree > 0.85);
  }
}

TEST_CASE("dnn labeller: clear errors for a missing or unreadable model", "[segment]") {
  vpr::segment::DnnOptions d;
  d.classes = 3;
  d.model = "/nonexistent/model.onnx";
  CHECK_THROWS_AS(vpr::segment::make_dnn(d), vpr::IoError);
  d.model = kCorridor + "0000000.jpg";  // not an ONNX model
  CHECK_THROWS_AS(vpr::segment::make_dnn(d), vpr::FormatError);
  d.classes = 1;
  CHECK_THROWS_AS(vpr::segment::make_dnn(d), vpr::UsageError);
}

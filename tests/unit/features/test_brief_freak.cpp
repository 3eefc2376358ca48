// BRIEF and FREAK descriptors: sizes, border rule, known answers on synthetic images, the pair tables,
// determinism, thread safety, and behaviour on real images (ukbench 40-55, held out from the FREAK
// training set): bit balance, translation and rotation.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "vpr/core/error.hpp"
#include "vpr/features/brief.hpp"
#include "vpr/features/freak.hpp"

namespace {

using vpr::features::Brief;
using vpr::features::Freak;

std::string ukbench_path(int index) {
  char name[64];
  std::snprintf(name, sizeof name, "ukbench%05d.jpg", index);
  return std::string(VPR_SOURCE_DIR) + "/tests/data/ukbench_first56/images/" + name;
}

// Held-out image `index` (40..55) as grayscale, read once.
const cv::Mat& held_out(int index) {
  static const std::map<int, cv::Mat> images = [] {
    std::map<int, cv::Mat> m;
    for (int i = 40; i < 56; ++i) {
      cv::Mat gray = cv::imread(ukbench_path(i), cv::IMREAD_GRAYSCALE);
      if (gray.empty()) throw std::runtime_error("cannot read " + ukbench_path(i));
      m.emplace(i, gray);
    }
    return m;
  }();
  return images.at(index);
}

// The paper's benchmark keypoints: FAST threshold 10, the 1000 strongest (ties by position);
// class_id = rank, so that keypoints can be followed through the border rule.
std::vector<cv::KeyPoint> fast_keypoints(const cv::Mat& gray) {
  std::vector<cv::KeyPoint> keypoints;
  cv::FAST(gray, keypoints, 10, true);
  std::stable_sort(keypoints.begin(), keypoints.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    if (a.response != b.response) return a.response > b.response;
    if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
    return a.pt.x < b.pt.x;
  });
  if (keypoints.size() > 1000) keypoints.resize(1000);
  for (std::size_t i = 0; i < keypoints.size(); ++i) keypoints[i].class_id = static_cast<int>(i);
  return keypoints;
}

bool bit_of(const cv::Mat& descriptors, int row, int bit) {
  return ((descriptors.at<std::uint8_t>(row, bit / 8) >> (bit % 8)) & 1) != 0;
}

int hamming(const cv::Mat& a, int ra, const cv::Mat& b, int rb) {
  return static_cast<int>(cv::norm(a.row(ra), b.row(rb), cv::NORM_HAMMING));
}

cv::Mat noise_image(int cols, int rows, std::uint64_t seed) {
  cv::Mat image(rows, cols, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

cv::KeyPoint keypoint_at(float x, float y, int id, float size = 7.0f) {
  cv::KeyPoint kp(x, y, size);
  kp.class_id = id;
  return kp;
}

std::vector<int> ids_of(const std::vector<cv::KeyPoint>& keypoints) {
  std::vector<int> ids;
  for (const cv::KeyPoint& kp : keypoints) ids.push_back(kp.class_id);
  return ids;
}

// Fraction of ones of every bit over the held-out images.
std::vector<double> ones_fraction(cv::Feature2D& extractor) {
  const int bits = extractor.descriptorSize() * 8;
  std::vector<double> ones(static_cast<std::size_t>(bits), 0.0);
  int rows = 0;
  for (int i = 40; i < 56; ++i) {
    std::vector<cv::KeyPoint> keypoints = fast_keypoints(held_out(i));
    cv::Mat descriptors;
    extractor.compute(held_out(i), keypoints, descriptors);
    for (int r = 0; r < descriptors.rows; ++r) {
      for (int b = 0; b < bits; ++b) ones[static_cast<std::size_t>(b)] += bit_of(descriptors, r, b) ? 1.0 : 0.0;
    }
    rows += descriptors.rows;
  }
  REQUIRE(rows > 10000);
  for (double& o : ones) o /= static_cast<double>(rows);
  return ones;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Rows of `a` and `b` that describe the same keypoint (same class_id).
std::vector<std::pair<int, int>> corresponding_rows(const std::vector<cv::KeyPoint>& a,
                                                    const std::vector<cv::KeyPoint>& b) {
  std::map<int, int> row_of_b;
  for (std::size_t j = 0; j < b.size(); ++j) row_of_b[b[j].class_id] = static_cast<int>(j);
  std::vector<std::pair<int, int>> rows;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto it = row_of_b.find(a[i].class_id);
    if (it != row_of_b.end()) rows.emplace_back(static_cast<int>(i), it->second);
  }
  return rows;
}

}  // namespace

TEST_CASE("BRIEF and FREAK report their sizes, type and norm", "[features][brief][freak]") {
  CHECK(Brief(128).descriptorSize() == 16);
  CHECK(Brief(256).descriptorSize() == 32);
  CHECK(Brief(512).descriptorSize() == 64);
  CHECK(Brief().bits() == 256);
  CHECK(Brief::create(512)->descriptorSize() == 64);
  CHECK(Brief().descriptorType() == CV_8U);
  CHECK(Brief().defaultNorm() == cv::NORM_HAMMING);
  CHECK(Brief().getDefaultName() == "Feature2D.BRIEF");
  CHECK(Freak().descriptorSize() == 64);
  CHECK(Freak::create()->descriptorSize() == 64);
  CHECK(Freak().descriptorType() == CV_8U);
  CHECK(Freak().defaultNorm() == cv::NORM_HAMMING);
  CHECK(Freak().getDefaultName() == "Feature2D.FREAK");

  const cv::Mat image = noise_image(200, 160, 1);
  for (int bits : {128, 256, 512}) {
    std::vector<cv::KeyPoint> keypoints = {keypoint_at(100, 80, 0), keypoint_at(60, 70, 1)};
    cv::Mat descriptors;
    Brief(bits).compute(image, keypoints, descriptors);
    CHECK(descriptors.rows == 2);
    CHECK(descriptors.cols == bits / 8);
    CHECK(descriptors.type() == CV_8UC1);
  }
  std::vector<cv::KeyPoint> keypoints = {keypoint_at(100, 80, 0)};
  cv::Mat descriptors;
  Freak().compute(image, keypoints, descriptors);
  CHECK(descriptors.rows == 1);
  CHECK(descriptors.cols == 64);
  CHECK(descriptors.type() == CV_8UC1);
}

TEST_CASE("BRIEF and FREAK reject bad parameters and images", "[features][brief][freak]") {
  for (int bits : {0, 64, 127, 255, 1024, -256}) CHECK_THROWS_AS(Brief(bits), vpr::UsageError);
  CHECK_THROWS_AS(Freak(true, true, 0.0f), vpr::UsageError);
  CHECK_THROWS_AS(Freak(true, true, -1.0f), vpr::UsageError);
  CHECK_THROWS_AS(Freak(true, true, std::numeric_limits<float>::quiet_NaN()), vpr::UsageError);

  Brief brief;
  Freak freak;
  const cv::Mat gray = noise_image(200, 160, 2);
  cv::Mat colour;
  cv::cvtColor(gray, colour, cv::COLOR_GRAY2BGR);
  cv::Mat wide;
  gray.convertTo(wide, CV_16U);
  for (cv::Feature2D* extractor : {static_cast<cv::Feature2D*>(&brief), static_cast<cv::Feature2D*>(&freak)}) {
    std::vector<cv::KeyPoint> keypoints = {keypoint_at(100, 80, 0)};
    cv::Mat descriptors;
    CHECK_THROWS_AS(extractor->compute(colour, keypoints, descriptors), vpr::UsageError);
    CHECK_THROWS_AS(extractor->compute(wide, keypoints, descriptors), vpr::UsageError);
    CHECK_THROWS_AS(extractor->compute(cv::Mat(), keypoints, descriptors), vpr::UsageError);
    // No detector: only provided keypoints.
    CHECK_THROWS_AS(extractor->detectAndCompute(gray, cv::noArray(), keypoints, descriptors, false), vpr::UsageError);
    extractor->detectAndCompute(gray, cv::noArray(), keypoints, descriptors, true);
    CHECK(descriptors.rows == 1);
    // No keypoints: no rows.
    std::vector<cv::KeyPoint> none;
    extractor->compute(gray, none, descriptors);
    CHECK(none.empty());
    CHECK(descriptors.rows == 0);
  }

  // Scale-normalised FREAK needs a positive size; a throw leaves the keypoints untouched.
  std::vector<cv::KeyPoint> keypoints = {keypoint_at(5, 5, 0), keypoint_at(100, 80, 1, 0.0f)};
  cv::Mat descriptors;
  CHECK_THROWS_AS(freak.compute(gray, keypoints, descriptors), vpr::UsageError);
  REQUIRE(keypoints.size() == 2);
  CHECK(keypoints[0].class_id == 0);
  Freak(true, false).compute(gray, keypoints, descriptors);  // sizes do not matter without scale
  CHECK(ids_of(keypoints) == std::vector<int>{1});
}

TEST_CASE("keypoints too close to the border are removed, the order of the rest is kept", "[features][brief][freak]") {
  const int cols = 200;
  const int rows = 150;
  const cv::Mat image = noise_image(cols, rows, 3);
  const float nan = std::numeric_limits<float>::quiet_NaN();

  SECTION("BRIEF: the keypoint pixel must be at least S/2 + 4 = 28 px from every border") {
    REQUIRE(vpr::features::kBriefBorder == 28);
    const float far_x = static_cast<float>(cols - 1 - 28);
    const float far_y = static_cast<float>(rows - 1 - 28);
    std::vector<cv::KeyPoint> keypoints = {
        keypoint_at(100, 75, 0),       keypoint_at(27, 75, 1),        keypoint_at(28, 75, 2),
        keypoint_at(far_x, 75, 3),     keypoint_at(far_x + 1, 75, 4), keypoint_at(100, 27.4f, 5),
        keypoint_at(100, 27.6f, 6),    keypoint_at(100, far_y, 7),    keypoint_at(100, far_y + 0.6f, 8),
        keypoint_at(nan, 75, 9),       keypoint_at(-1e30f, 75, 10),   keypoint_at(28, 28, 11),
        keypoint_at(far_x, far_y, 12), keypoint_at(1e30f, 1e30f, 13), keypoint_at(50, 60, 14)};
    cv::Mat descriptors;
    Brief().compute(image, keypoints, descriptors);
    CHECK(ids_of(keypoints) == std::vector<int>{0, 2, 3, 6, 7, 11, 12, 14});
    CHECK(descriptors.rows == static_cast<int>(keypoints.size()));
    // Row r is the descriptor of keypoints[r]: computing the survivors alone gives the same rows.
    for (std::size_t r = 0; r < keypoints.size(); ++r) {
      std::vector<cv::KeyPoint> one = {keypoints[r]};
      cv::Mat single;
      Brief().compute(image, one, single);
      REQUIRE(single.rows == 1);
      CHECK(hamming(single, 0, descriptors, static_cast<int>(r)) == 0);
    }
  }

  SECTION("FREAK: the pattern (radius 22 px at size 7, 44 px at size 14) must fit") {
    const float far_x = static_cast<float>(cols - 1) - 22.0f;
    std::vector<cv::KeyPoint> keypoints = {keypoint_at(100, 75, 0),
                                           keypoint_at(21.99f, 75, 1),
                                           keypoint_at(22.01f, 75, 2),
                                           keypoint_at(far_x - 0.01f, 75, 3),
                                           keypoint_at(far_x + 0.01f, 75, 4),
                                           keypoint_at(100, 21.99f, 5),
                                           keypoint_at(100, 22.01f, 6),
                                           keypoint_at(nan, nan, 7),
                                           keypoint_at(43.9f, 75, 8, 14.0f),
                                           keypoint_at(44.1f, 75, 9, 14.0f),
                                           keypoint_at(60, 60, 10)};
    cv::Mat descriptors;
    Freak().compute(image, keypoints, descriptors);
    CHECK(ids_of(keypoints) == std::vector<int>{0, 2, 3, 6, 9, 10});
    CHECK(descriptors.rows == static_cast<int>(keypoints.size()));
    for (std::size_t r = 0; r < keypoints.size(); ++r) {
      std::vector<cv::KeyPoint> one = {keypoints[r]};
      cv::Mat single;
      Freak().compute(image, one, single);
      REQUIRE(single.rows == 1);
      CHECK(hamming(single, 0, descriptors, static_cast<int>(r)) == 0);
    }
    // Without scale normalisation the size is ignored: 22 px whatever it is.
    std::vector<cv::KeyPoint> sized = {keypoint_at(30, 75, 0, 14.0f), keypoint_at(21, 75, 1, 1.0f)};
    Freak(true, false).compute(image, sized, descriptors);
    CHECK(ids_of(sized) == std::vector<int>{0});
  }
}

// I = x on a 240x120 image and I = y on its 120x240 transpose.
static std::pair<cv::Mat, cv::Mat> ramps() {
  cv::Mat horizontal(120, 240, CV_8UC1);
  cv::Mat vertical(240, 120, CV_8UC1);
  for (int y = 0; y < 120; ++y) {
    for (int x = 0; x < 240; ++x) {
      horizontal.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x);
      vertical.at<std::uint8_t>(x, y) = static_cast<std::uint8_t>(x);
    }
  }
  return {horizontal, vertical};
}

TEST_CASE("BRIEF bits have the known answer on intensity ramps", "[features][brief]") {
  // Smoothing keeps a linear ramp linear (symmetric kernel), so bit i = [x1 < x2] on a horizontal
  // ramp and [y1 < y2] on a vertical one, for every pair of the table.
  const auto [horizontal, vertical] = ramps();
  const auto pairs = vpr::features::brief_pairs();
  for (const cv::Mat* image : {&horizontal, &vertical}) {
    const bool along_x = image == &horizontal;
    std::vector<cv::KeyPoint> keypoints = {keypoint_at(along_x ? 120.0f : 60.0f, along_x ? 60.0f : 120.0f, 0),
                                           keypoint_at(along_x ? 90.4f : 70.0f, along_x ? 70.0f : 90.4f, 1)};
    cv::Mat descriptors;
    Brief(512).compute(*image, keypoints, descriptors);
    REQUIRE(descriptors.rows == 2);
    int mismatches = 0;
    for (int r = 0; r < 2; ++r) {
      for (int i = 0; i < 512; ++i) {
        const auto& p = pairs[static_cast<std::size_t>(i)];
        const bool expected = along_x ? (p.x1 < p.x2) : (p.y1 < p.y2);
        if (bit_of(descriptors, r, i) != expected) ++mismatches;
      }
    }
    CHECK(mismatches == 0);
  }
}

TEST_CASE("FREAK fields and orientation have the known answer on intensity ramps", "[features][freak]") {
  // On I = x (or y) every field's box mean is the x (y) of its centre, exactly.
  const auto [horizontal, vertical] = ramps();
  const auto fields = vpr::features::freak_pattern();
  const auto pairs = vpr::features::freak_pairs();
  const double scale = 22.0 * 10.0 / 7.0;  // keypoint size 10

  // The image is a staircase (constant pixels), so a box mean is the field's coordinate only up to
  // 1/(8 L) for a box of side L >= 1 px: pairs closer than 0.3 px along the ramp are near ties.
  SECTION("unoriented: bit k = [coordinate of field a > coordinate of field b]") {
    for (const cv::Mat* image : {&horizontal, &vertical}) {
      const bool along_x = image == &horizontal;
      std::vector<cv::KeyPoint> keypoints = {keypoint_at(along_x ? 117.3f : 60.0f, along_x ? 60.0f : 117.3f, 0, 10.0f)};
      keypoints[0].angle = 123.0f;
      cv::Mat descriptors;
      Freak(false).compute(*image, keypoints, descriptors);
      REQUIRE(descriptors.rows == 1);
      CHECK(keypoints[0].angle == 123.0f);  // left alone without orientation
      int mismatches = 0;
      int checked = 0;
      for (int k = 0; k < 512; ++k) {
        const auto& a = fields[pairs[static_cast<std::size_t>(k)].a];
        const auto& b = fields[pairs[static_cast<std::size_t>(k)].b];
        const double diff = scale * (along_x ? a.x - b.x : a.y - b.y);
        if (std::abs(diff) < 0.3) continue;
        ++checked;
        if (bit_of(descriptors, 0, k) != (diff > 0.0)) ++mismatches;
      }
      CHECK(checked > 400);
      CHECK(mismatches == 0);
    }
  }

  SECTION("oriented: the angle follows the intensity gradient") {
    auto angle_on = [](const cv::Mat& image, float x, float y) {
      std::vector<cv::KeyPoint> keypoints = {keypoint_at(x, y, 0)};
      keypoints[0].angle = -1.0f;
      cv::Mat descriptors;
      Freak().compute(image, keypoints, descriptors);
      REQUIRE(keypoints.size() == 1);
      const double angle = static_cast<double>(keypoints[0].angle);
      CHECK(angle >= 0.0);
      CHECK(angle < 360.0);
      return angle;
    };
    const double along_x = angle_on(horizontal, 120.0f, 60.0f);
    CHECK(std::min(along_x, 360.0 - along_x) < 1e-6);
    CHECK(angle_on(vertical, 60.0f, 120.0f) == Approx(90.0).margin(1e-6));
    cv::Mat flipped;
    cv::flip(horizontal, flipped, 1);  // I = 239 - x: brighter to the left
    CHECK(angle_on(flipped, 120.0f, 60.0f) == Approx(180.0).margin(1e-6));
    // A ramp along 150 degrees (image axes, y down), quantised to 8 bits.
    cv::Mat tilted(200, 200, CV_8UC1);
    const double c = std::cos(150.0 * CV_PI / 180.0);
    const double s = std::sin(150.0 * CV_PI / 180.0);
    for (int y = 0; y < 200; ++y) {
      for (int x = 0; x < 200; ++x) {
        tilted.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(128.0 + 0.8 * (c * (x - 100) + s * (y - 100)));
      }
    }
    CHECK(angle_on(tilted, 100.0f, 100.0f) == Approx(150.0).margin(1.0));
  }
}

TEST_CASE("the BRIEF pair table: 512 G II pairs in the patch, shorter BRIEFs are prefixes", "[features][brief]") {
  const auto pairs = vpr::features::brief_pairs();
  REQUIRE(pairs.size() == 512);
  std::set<std::vector<int>> distinct;
  double sum = 0.0;
  double sum_sq = 0.0;
  for (const auto& p : pairs) {
    for (int c : {p.x1, p.y1, p.x2, p.y2}) {
      CHECK(c >= -24);
      CHECK(c <= 24);
      sum += c;
      sum_sq += static_cast<double>(c) * c;
    }
    CHECK((p.x1 != p.x2 || p.y1 != p.y2));
    distinct.insert({std::min(p.x1 * 100 + p.y1, p.x2 * 100 + p.y2), std::max(p.x1 * 100 + p.y1, p.x2 * 100 + p.y2)});
  }
  CHECK(distinct.size() == 512);
  // Coordinates ~ N(0, (48/5)^2): mean near 0, standard deviation near 9.6 (a little less: clipped).
  const double mean = sum / 2048.0;
  const double sd = std::sqrt(sum_sq / 2048.0 - mean * mean);
  CHECK(std::abs(mean) < 0.7);
  CHECK(sd > 8.8);
  CHECK(sd < 10.2);

  const cv::Mat& image = held_out(40);
  std::vector<cv::KeyPoint> keypoints = fast_keypoints(image);
  cv::Mat d128, d256, d512;
  std::vector<cv::KeyPoint> k128 = keypoints, k256 = keypoints, k512 = keypoints;
  Brief(128).compute(image, k128, d128);
  Brief(256).compute(image, k256, d256);
  Brief(512).compute(image, k512, d512);
  REQUIRE(d512.rows > 500);
  REQUIRE(d128.rows == d512.rows);
  REQUIRE(d256.rows == d512.rows);
  CHECK(cv::norm(d128, d512.colRange(0, 16), cv::NORM_HAMMING) == 0.0);
  CHECK(cv::norm(d256, d512.colRange(0, 32), cv::NORM_HAMMING) == 0.0);
}

TEST_CASE("the FREAK pattern and the learned pair table", "[features][freak]") {
  const auto fields = vpr::features::freak_pattern();
  REQUIRE(fields.size() == 43);
  double reach = 0.0;
  for (int ring = 0; ring < 7; ++ring) {
    const double radius =
        std::hypot(fields[static_cast<std::size_t>(6 * ring)].x, fields[static_cast<std::size_t>(6 * ring)].y);
    for (int m = 0; m < 6; ++m) {
      const auto& f = fields[static_cast<std::size_t>(6 * ring + m)];
      CHECK(std::hypot(f.x, f.y) == Approx(radius));
      const double expected = 60.0 * m + (ring % 2 == 1 ? 30.0 : 0.0);
      double angle = std::atan2(f.y, f.x) * 180.0 / CV_PI;
      if (angle < -1e-9) angle += 360.0;
      CHECK(angle == Approx(expected).margin(1e-9));
      reach = std::max(reach, std::hypot(f.x, f.y) + f.sigma);
    }
    if (ring > 0) {  // radii and sigmas shrink towards the centre
      const auto& outer = fields[static_cast<std::size_t>(6 * (ring - 1))];
      CHECK(radius < std::hypot(outer.x, outer.y));
      CHECK(fields[static_cast<std::size_t>(6 * ring)].sigma < outer.sigma);
    }
  }
  CHECK(fields[42].x == 0.0);
  CHECK(fields[42].y == 0.0);
  CHECK(fields[42].sigma < fields[36].sigma);
  CHECK(reach == Approx(1.0));

  const auto orientation = vpr::features::freak_orientation_pairs();
  REQUIRE(orientation.size() == 45);
  std::set<std::pair<int, int>> seen;
  for (const auto& p : orientation) {
    const auto& a = fields[p.a];
    const auto& b = fields[p.b];
    CHECK(p.a / 6 == p.b / 6);                                                                 // same ring
    CHECK(std::hypot(a.x - b.x, a.y - b.y) >= std::sqrt(3.0) * std::hypot(a.x, a.y) - 1e-12);  // >= 120 degrees apart
    seen.insert({std::min(p.a, p.b), std::max(p.a, p.b)});
  }
  CHECK(seen.size() == 45);

  const auto pairs = vpr::features::freak_pairs();
  REQUIRE(pairs.size() == 512);
  std::set<int> columns;
  for (const auto& p : pairs) {
    CHECK(p.a < 43);
    CHECK(p.b < p.a);
    columns.insert(vpr::features::freak_pair_index(p.a, p.b));
  }
  CHECK(columns.size() == 512);
  CHECK(vpr::features::freak_pair_index(1, 0) == 0);
  CHECK(vpr::features::freak_pair_index(42, 41) == 902);
  CHECK_THROWS_AS(vpr::features::freak_pair_index(3, 3), vpr::UsageError);
  CHECK_THROWS_AS(vpr::features::freak_pair_index(43, 0), vpr::UsageError);
}

TEST_CASE("FREAK descriptors are columns of freak_all_pairs", "[features][freak]") {
  const cv::Mat& image = held_out(41);
  for (bool oriented : {true, false}) {
    std::vector<cv::KeyPoint> a = fast_keypoints(image);
    std::vector<cv::KeyPoint> b = a;
    cv::Mat descriptors;
    Freak(oriented).compute(image, a, descriptors);
    const cv::Mat all = vpr::features::freak_all_pairs(image, b, {oriented, true, 22.0f});
    REQUIRE(all.cols == 113);
    REQUIRE(all.rows == descriptors.rows);
    REQUIRE(a.size() == b.size());
    REQUIRE(descriptors.rows > 500);
    int mismatches = 0;
    for (int r = 0; r < descriptors.rows; ++r) {
      const auto ru = static_cast<std::size_t>(r);
      CHECK(a[ru].class_id == b[ru].class_id);
      CHECK(a[ru].angle == b[ru].angle);
      for (int k = 0; k < 512; ++k) {
        const auto& p = vpr::features::freak_pairs()[static_cast<std::size_t>(k)];
        if (bit_of(descriptors, r, k) != bit_of(all, r, vpr::features::freak_pair_index(p.a, p.b))) ++mismatches;
      }
      for (int pad = 903; pad < 904; ++pad) CHECK_FALSE(bit_of(all, r, pad));
    }
    CHECK(mismatches == 0);
  }
}

TEST_CASE("BRIEF and FREAK are deterministic and safe to call from two threads", "[features][brief][freak]") {
  Brief brief(512);
  Freak freak;
  for (cv::Feature2D* extractor : {static_cast<cv::Feature2D*>(&brief), static_cast<cv::Feature2D*>(&freak)}) {
    // Sequential reference results for 4 images.
    std::vector<cv::Mat> expected(4);
    std::vector<std::vector<cv::KeyPoint>> expected_keypoints(4);
    for (int i = 0; i < 4; ++i) {
      const auto iu = static_cast<std::size_t>(i);
      expected_keypoints[iu] = fast_keypoints(held_out(42 + i));
      extractor->compute(held_out(42 + i), expected_keypoints[iu], expected[iu]);
      REQUIRE(expected[iu].rows > 500);
    }
    // Again: the same bytes.
    for (int i = 0; i < 4; ++i) {
      std::vector<cv::KeyPoint> keypoints = fast_keypoints(held_out(42 + i));
      cv::Mat again;
      extractor->compute(held_out(42 + i), keypoints, again);
      CHECK(cv::norm(again, expected[static_cast<std::size_t>(i)], cv::NORM_HAMMING) == 0.0);
    }
    // Two threads, the same object, different images, several rounds.
    std::vector<cv::Mat> results(8);
    std::vector<std::vector<cv::KeyPoint>> keypoints(8);
    auto work = [&](int first) {
      for (int j = first; j < 8; j += 2) {
        const auto ju = static_cast<std::size_t>(j);
        keypoints[ju] = fast_keypoints(held_out(42 + j % 4));
        extractor->compute(held_out(42 + j % 4), keypoints[ju], results[ju]);
      }
    };
    std::thread t0(work, 0);
    std::thread t1(work, 1);
    t0.join();
    t1.join();
    for (int j = 0; j < 8; ++j) {
      const auto ju = static_cast<std::size_t>(j);
      const auto& want = expected[static_cast<std::size_t>(j % 4)];
      REQUIRE(results[ju].size() == want.size());
      CHECK(cv::norm(results[ju], want, cv::NORM_HAMMING) == 0.0);
      CHECK(ids_of(keypoints[ju]) == ids_of(expected_keypoints[static_cast<std::size_t>(j % 4)]));
    }
  }
}

TEST_CASE("every bit is informative on held-out real images", "[features][brief][freak]") {
  // ukbench 40-55, FAST 10, 1000 strongest: no bit nearly constant, and about half the bits set.
  Brief brief256(256);
  Brief brief512(512);
  Freak freak;
  for (cv::Feature2D* extractor : {static_cast<cv::Feature2D*>(&brief256), static_cast<cv::Feature2D*>(&brief512),
                                   static_cast<cv::Feature2D*>(&freak)}) {
    INFO(extractor->getDefaultName() << " " << extractor->descriptorSize() * 8 << " bits");
    const std::vector<double> ones = ones_fraction(*extractor);
    const auto [lo, hi] = std::minmax_element(ones.begin(), ones.end());
    CHECK(*lo >= 0.05);
    CHECK(*hi <= 0.95);
    CHECK(std::abs(median(ones) - 0.5) < 0.05);
    if (extractor != &freak) {  // random pairs of a smoothed patch: close to balanced
      CHECK(*lo >= 0.3);
      CHECK(*hi <= 0.7);
    }
  }
}

TEST_CASE("descriptors follow an integer translation of a real image exactly", "[features][brief][freak]") {
  Brief brief;
  Freak freak;
  for (int i : {43, 47, 51}) {
    const cv::Mat& image = held_out(i);
    const int dx = 13;
    const int dy = 7;
    const cv::Mat shifted = image(cv::Rect(dx, dy, image.cols - dx, image.rows - dy)).clone();
    for (cv::Feature2D* extractor : {static_cast<cv::Feature2D*>(&brief), static_cast<cv::Feature2D*>(&freak)}) {
      std::vector<cv::KeyPoint> original = fast_keypoints(image);
      std::vector<cv::KeyPoint> moved = original;
      for (cv::KeyPoint& kp : moved) kp.pt -= cv::Point2f(static_cast<float>(dx), static_cast<float>(dy));
      cv::Mat a, b;
      extractor->compute(image, original, a);
      extractor->compute(shifted, moved, b);
      const auto rows = corresponding_rows(original, moved);
      REQUIRE(rows.size() > 500);
      int identical = 0;
      long total = 0;
      for (const auto& [ra, rb] : rows) {
        const int d = hamming(a, ra, b, rb);
        identical += d == 0 ? 1 : 0;
        total += d;
      }
      INFO(extractor->getDefaultName());
      CHECK(identical == static_cast<int>(rows.size()));
      CHECK(total == 0);
    }
  }
}

TEST_CASE("FREAK is rotation invariant, BRIEF is not (30 degrees)", "[features][brief][freak]") {
  Brief brief;  // 256 bits
  Freak freak;
  Freak unoriented(false);
  double brief_sum = 0.0, freak_sum = 0.0, unoriented_sum = 0.0;
  int brief_n = 0, freak_n = 0, unoriented_n = 0, angle_ok = 0, angle_n = 0;
  for (int i : {40, 44, 48, 52, 55}) {
    const cv::Mat& image = held_out(i);
    const cv::Point2f centre(static_cast<float>(image.cols - 1) / 2.0f, static_cast<float>(image.rows - 1) / 2.0f);
    const cv::Mat m = cv::getRotationMatrix2D(centre, 30.0, 1.0);  // anticlockwise on screen
    cv::Mat rotated;
    cv::warpAffine(image, rotated, m, image.size(), cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    // Keypoints within 200 px of the centre: their patterns are inside the picture in both images.
    std::vector<cv::KeyPoint> original, moved;
    for (cv::KeyPoint kp : fast_keypoints(image)) {
      if (cv::norm(kp.pt - centre) > 200.0) continue;
      kp.angle = -1.0f;
      original.push_back(kp);
      const double x = static_cast<double>(kp.pt.x);
      const double y = static_cast<double>(kp.pt.y);
      kp.pt.x = static_cast<float>(m.at<double>(0, 0) * x + m.at<double>(0, 1) * y + m.at<double>(0, 2));
      kp.pt.y = static_cast<float>(m.at<double>(1, 0) * x + m.at<double>(1, 1) * y + m.at<double>(1, 2));
      moved.push_back(kp);
    }
    for (cv::Feature2D* extractor : {static_cast<cv::Feature2D*>(&brief), static_cast<cv::Feature2D*>(&freak),
                                     static_cast<cv::Feature2D*>(&unoriented)}) {
      std::vector<cv::KeyPoint> a = original, b = moved;
      cv::Mat da, db;
      extractor->compute(image, a, da);
      extractor->compute(rotated, b, db);
      const auto rows = corresponding_rows(a, b);
      REQUIRE(rows.size() > 300);
      const double bits = extractor->descriptorSize() * 8.0;
      for (const auto& [ra, rb] : rows) {
        const double d = hamming(da, ra, db, rb) / bits;
        if (extractor == &brief) {
          brief_sum += d;
          ++brief_n;
        } else if (extractor == &freak) {
          freak_sum += d;
          ++freak_n;
          // FREAK measured its own orientation (the input said -1); it turned by -30 degrees in
          // image axes (y down) where the picture turned 30 degrees anticlockwise.
          const auto ka = a[static_cast<std::size_t>(ra)].angle;
          const auto kb = b[static_cast<std::size_t>(rb)].angle;
          CHECK(ka >= 0.0f);
          CHECK(ka < 360.0f);
          double diff = static_cast<double>(kb - ka) + 30.0;
          diff -= 360.0 * std::round(diff / 360.0);
          angle_ok += std::abs(diff) < 15.0 ? 1 : 0;
          ++angle_n;
        } else {
          unoriented_sum += d;
          ++unoriented_n;
          CHECK(a[static_cast<std::size_t>(ra)].angle == -1.0f);
        }
      }
    }
  }
  const double brief_mean = brief_sum / brief_n;
  const double freak_mean = freak_sum / freak_n;
  const double unoriented_mean = unoriented_sum / unoriented_n;
  INFO("normalised Hamming distance under 30 degrees: BRIEF " << brief_mean << ", FREAK " << freak_mean
                                                              << ", FREAK without orientation " << unoriented_mean);
  CHECK(brief_mean > 0.2);
  CHECK(freak_mean < 0.08);
  CHECK(freak_mean < brief_mean / 3.0);
  CHECK(freak_mean < unoriented_mean / 3.0);
  CHECK(static_cast<double>(angle_ok) / angle_n > 0.95);
}

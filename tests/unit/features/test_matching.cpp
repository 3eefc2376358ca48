// Matching quality of the extractors under known geometry (tests/support/matching_eval.hpp): nearest
// neighbours by exact Hamming distance, correct within 3 px of the true projection. Real images:
// ukbench 40, 44, 48, 52 (four different objects, all held out from FREAK's training set) and the graf
// pair. Thresholds come from the measurements quoted beside them (bench_descriptors --images
// 40,44,48,52; pooled over the four images, 1000 keypoints, default extractor options), with a margin
// that a real regression would cross but the platform's floating-point noise would not.
// docs/descriptors.md has the full table over all 16 held-out images.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <vpr/core/hamming.hpp>
#include <vpr/features/extractor.hpp>

#include "matching_eval.hpp"

namespace {

using vpr::test::MatchingResult;

const std::string kData = std::string(VPR_SOURCE_DIR) + "/tests/data";
constexpr int kImages[] = {40, 44, 48, 52};

const std::vector<cv::Mat>& held_out() {
  static const std::vector<cv::Mat> images = [] {
    std::vector<cv::Mat> v;
    for (const int i : kImages) v.push_back(vpr::test::ukbench_image(kData, i));
    return v;
  }();
  return images;
}

vpr::features::Extractor make(const std::string& descriptor, const std::string& detector = "") {
  vpr::features::ExtractorOptions o;
  o.descriptor = descriptor;
  o.detector = detector;
  return vpr::features::Extractor(o);
}

// Counts pooled over the held-out images for one named standard transformation.
MatchingResult pooled(const vpr::features::Extractor& extractor, const std::string& transformation) {
  MatchingResult sum;
  for (const cv::Mat& image : held_out())
    sum += vpr::test::evaluate(extractor, image, vpr::test::standard_transformation(image.size(), transformation));
  return sum;
}

// The chance level: the measured random-bits precision, but at least 1 / (second-image keypoints per
// pair), what a uniform pick among them gives when one is right (the measured count can be 0).
double chance(const MatchingResult& r, std::size_t pairs) {
  if (r.keypoints2 == 0) return 1.0;
  return std::max(r.random_precision(), static_cast<double>(pairs) / static_cast<double>(r.keypoints2));
}

}  // namespace

TEST_CASE("matching_eval: homographies, the homography file and exact nearest neighbours", "[features][matching]") {
  const cv::Size size(640, 480);
  const cv::Matx33d R = vpr::test::rotation_about_centre(size, 90.0);
  const cv::Vec3d centre = R * cv::Vec3d(319.5, 239.5, 1.0);
  CHECK(centre[0] == Approx(319.5));
  CHECK(centre[1] == Approx(239.5));
  // 90 degrees anticlockwise on screen (y down): a point right of the centre goes above it.
  const cv::Vec3d right = R * cv::Vec3d(419.5, 239.5, 1.0);
  CHECK(right[0] == Approx(319.5));
  CHECK(right[1] == Approx(139.5));
  const cv::Vec3d corner = vpr::test::scale_about_centre(size, 2.0) * cv::Vec3d(0.0, 0.0, 1.0);
  CHECK(corner[0] == Approx(-319.5));
  CHECK(corner[1] == Approx(-239.5));

  std::vector<std::string> names;
  for (const auto& t : vpr::test::standard_transformations(size)) names.push_back(t.name);
  CHECK(names == std::vector<std::string>{"identity", "rot15", "rot30", "rot45", "scale0.7", "scale1.4", "blur2",
                                          "bright+40", "gain0.7"});
  CHECK_THROWS_AS(vpr::test::standard_transformation(size, "rot90"), std::invalid_argument);

  const vpr::test::ImagePair graf = vpr::test::graf_pair(kData + "/opencv_graf_homography");
  CHECK(graf.first.size() == cv::Size(800, 640));
  CHECK(graf.second.size() == cv::Size(800, 640));
  CHECK(graf.H(0, 0) == Approx(7.6285898e-01));
  CHECK(graf.H(0, 2) == Approx(2.2567123e+02));
  CHECK(graf.H(2, 0) == Approx(3.4663091e-04));
  CHECK_THROWS(vpr::test::read_homography(kData + "/opencv_graf_homography/H1to3p.xml", "H12"));
  CHECK_THROWS(vpr::test::read_homography(kData + "/no_such_file.xml", "H13"));

  // nearest_neighbours against a bit-by-bit scan, at a width that is not a multiple of 64.
  for (const std::size_t bits : {std::size_t{256}, std::size_t{486}}) {
    const vpr::BitMatrix q = vpr::test::random_bits(bits, 150, 7);
    const vpr::BitMatrix r = vpr::test::random_bits(bits, 333, 8);
    CHECK_FALSE(q.padding_dirty());
    const auto nn = vpr::test::nearest_neighbours(q, r);
    REQUIRE(nn.size() == q.rows());
    for (std::size_t i = 0; i < q.rows(); ++i) {
      std::size_t best = 0;
      std::uint32_t best_d = vpr::hamming::naive_distance(q.row(i), r.row(0), q.stride_words());
      for (std::size_t j = 1; j < r.rows(); ++j) {
        const std::uint32_t d = vpr::hamming::naive_distance(q.row(i), r.row(j), q.stride_words());
        if (d < best_d) {
          best_d = d;
          best = j;
        }
      }
      CHECK(nn[i] == best);
    }
  }
  CHECK_THROWS_AS(vpr::test::nearest_neighbours(vpr::test::random_bits(256, 2, 1), vpr::test::random_bits(512, 2, 1)),
                  std::invalid_argument);
}

TEST_CASE("matching_eval: the identity matches everything, random bits match by chance", "[features][matching]") {
  const auto orb = make("orb");
  const MatchingResult r = vpr::test::evaluate(
      orb, held_out().front(), vpr::test::standard_transformation(held_out().front().size(), "identity"));
  CHECK(r.keypoints1 == 1000);
  CHECK(r.matches == 1000);
  CHECK(r.repeatable == 1000);
  CHECK(r.precision() > 0.99);  // measured 1.000: the same image gives the same descriptors
  // Random strings: a uniform pick among 1000 keypoints, a few of which lie within 3 px (ORB keeps
  // several octaves at one spot): measured 0.0075 over 16 images.
  CHECK(r.random_precision() < 0.03);
}

TEST_CASE("ORB and FREAK keep their precision under a 30 degree rotation, BRIEF loses it", "[features][matching]") {
  // Measured (rot30 / identity): ORB 0.773 / 1.000, FREAK 0.731 / 1.000, BRIEF 0.040 / 1.000;
  // BRIEF at 45 degrees falls to chance (0.001). The invariant ones are asserted at 0.5, BRIEF below
  // a quarter of its unrotated precision (the brief asked for half; a quarter still has a 6x margin).
  for (const char* name : {"orb", "freak"}) {
    const auto ex = make(name);
    const MatchingResult rot = pooled(ex, "rot30");
    INFO(name << " rot30: precision " << rot.precision() << " over " << rot.matches << ", random "
              << rot.random_precision());
    CHECK(rot.matches > 3600);  // ~4 x 960: the rotated frame cuts off the corners
    CHECK(rot.precision() >= 0.5);
    CHECK(rot.precision() >= 25 * chance(rot, held_out().size()));
  }
  const auto brief = make("brief");
  const MatchingResult unrotated = pooled(brief, "identity");
  const MatchingResult rot = pooled(brief, "rot30");
  INFO("BRIEF identity " << unrotated.precision() << ", rot30 " << rot.precision());
  CHECK(unrotated.precision() > 0.99);
  CHECK(rot.precision() < 0.25 * unrotated.precision());
  // The loss is BRIEF's, not the detector's: FAST still repeats (measured 0.81 of the keypoints).
  CHECK(rot.repeatability() > 0.7);
}

TEST_CASE("BRIEF is as precise as ORB when nothing rotates", "[features][matching]") {
  // Photometric changes without geometry. Measured, default detectors (ORB / BRIEF on FAST):
  //   bright+40 0.950 / 0.959, gain0.7 0.946 / 0.962, blur2 0.501 / 0.274.
  // Under blur the FAST keypoints do not repeat (0.28 of them have a partner within 3 px, ORB's
  // detector 0.68): that is the detector. On the same keypoints (BRIEF on ORB's detector):
  //   blur2 0.501 / 0.659, bright+40 0.950 / 0.975, gain0.7 0.946 / 0.976.
  // Asserted: BRIEF >= ORB - 0.03 on the same keypoints for all three, with default detectors for the
  // two brightness changes, and on blur2 for the share of repeatable keypoints matched correctly
  // (measured ORB 0.735, BRIEF 0.973 over 16 images).
  constexpr double kTolerance = 0.03;
  const auto orb = make("orb");
  const auto brief = make("brief");
  const auto brief_on_orb = make("brief", "orb");
  for (const char* t : {"blur2", "bright+40", "gain0.7"}) {
    const MatchingResult o = pooled(orb, t);
    const MatchingResult b = pooled(brief_on_orb, t);
    INFO(t << ": ORB " << o.precision() << ", BRIEF on ORB keypoints " << b.precision());
    CHECK(b.matches == o.matches);  // the same keypoints (BRIEF's border is within ORB's)
    CHECK(b.precision() >= o.precision() - kTolerance);
  }
  for (const char* t : {"bright+40", "gain0.7"}) {
    const MatchingResult o = pooled(orb, t);
    const MatchingResult b = pooled(brief, t);
    INFO(t << ": ORB " << o.precision() << ", BRIEF " << b.precision());
    CHECK(b.precision() >= o.precision() - kTolerance);
    CHECK(b.precision() > 0.9);
  }
  const MatchingResult o = pooled(orb, "blur2");
  const MatchingResult b = pooled(brief, "blur2");
  const double o_share = static_cast<double>(o.correct) / static_cast<double>(o.repeatable);
  const double b_share = static_cast<double>(b.correct) / static_cast<double>(b.repeatable);
  INFO("blur2, correct / repeatable: ORB " << o_share << ", BRIEF " << b_share);
  CHECK(b_share >= o_share - kTolerance);
}

TEST_CASE("every descriptor beats random bit strings by a wide margin under blur", "[features][matching]") {
  // blur2 (identity geometry, Gaussian sigma 2). Measured precision / random-bits precision:
  // orb 0.501 / 0.0025, brisk 0.226 / 0.0020, akaze 0.683 / 0.0013, brief 0.274 / 0.0008,
  // freak 0.168 / 0.0005: at least 110x. Asserted: 25x the chance level (the measured random
  // precision, at least 1 / keypoints) and an absolute 0.10.
  for (const char* name : {"orb", "brisk", "akaze", "brief", "freak"}) {
    const auto ex = make(name);
    const MatchingResult r = pooled(ex, "blur2");
    const double level = chance(r, held_out().size());
    INFO(name << ": precision " << r.precision() << ", random " << r.random_precision() << ", chance level " << level);
    CHECK(r.matches == 4000);
    CHECK(r.random_precision() < 0.02);
    CHECK(r.precision() >= 25 * level);
    CHECK(r.precision() >= 0.10);
  }
}

TEST_CASE("every descriptor finds correct matches on the real graf1 -> graf3 pair", "[features][matching]") {
  // A real viewpoint change (about 40 degrees out of plane) with its ground-truth homography.
  // Measured: orb 0.326, brisk 0.280, akaze 0.284, brief 0.156, freak 0.176; random <= 0.005.
  const vpr::test::ImagePair graf = vpr::test::graf_pair(kData + "/opencv_graf_homography");
  for (const char* name : {"orb", "brisk", "akaze", "brief", "freak"}) {
    const auto ex = make(name);
    const MatchingResult r = vpr::test::evaluate_pair(ex, graf.first, graf.second, graf.H);
    const double level = chance(r, 1);
    INFO(name << ": precision " << r.precision() << " over " << r.matches << ", random " << r.random_precision());
    CHECK(r.matches > 900);
    CHECK(r.precision() >= 25 * level);
    CHECK(r.precision() >= 0.10);
  }
}

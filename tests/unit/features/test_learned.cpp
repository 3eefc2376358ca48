// The learned descriptors (LDAHash-128, BinBoost-064): the compiled-in models are the ones their
// learners recorded, the extractor names the model in the header, and the patch-pair protocol of
// Brown & Winder (false positive rate at 95% recall) on held-apart images (ukbench 40-55: never in
// the training set, lib/vpr/features/models/README.md) shows that the learned projection beats the
// paper's baseline. The numbers are printed; docs/descriptors.md quotes them.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "vpr/core/error.hpp"
#include "vpr/features/binboost.hpp"
#include "vpr/features/brief.hpp"
#include "vpr/features/extractor.hpp"
#include "vpr/features/image.hpp"
#include "vpr/features/ldahash.hpp"
#include "vpr/features/patch_pairs.hpp"

namespace {

namespace vf = vpr::features;

std::string ukbench_path(int index) {
  char name[64];
  std::snprintf(name, sizeof name, "ukbench%05d.jpg", index);
  return std::string(VPR_SOURCE_DIR) + "/tests/data/ukbench_first56/images/" + name;
}

vf::Extractor make(const std::string& descriptor) {
  vf::ExtractorOptions o;
  o.descriptor = descriptor;
  return vf::Extractor(o);
}

// Patch pairs from the held-apart images 40..55, `views` seeded random transformations each.
vf::PatchPairs held_apart_pairs(const vf::Extractor& extractor, const vf::WarpSampling& sampling, int views,
                                std::uint64_t seed) {
  vf::set_opencv_threads(1);
  std::vector<cv::Mat> images;
  for (int i = 40; i < 56; ++i) images.push_back(vf::load_gray(ukbench_path(i)));
  return vf::make_patch_pairs(
      images, views, sampling, {}, [&](const cv::Mat& gray) { return extractor.keypoints(gray); }, {}, seed, 2);
}

int hamming(const std::uint8_t* a, const std::uint8_t* b, int bytes) {
  int d = 0;
  for (int k = 0; k < bytes; ++k) d += std::popcount(static_cast<unsigned>(a[k] ^ b[k]));
  return d;
}

// FPR95 of binary codes: codes[view] row key is the descriptor of pairs.views[view].keypoints[key].
double fpr95(const vf::PatchPairs& pairs, const std::vector<cv::Mat>& codes) {
  std::vector<double> m, n;
  for (const auto& p : pairs.pairs) {
    const auto& a = codes[p.view_a];
    const auto& b = codes[p.view_b];
    const double d =
        hamming(a.ptr<std::uint8_t>(static_cast<int>(p.key_a)), b.ptr<std::uint8_t>(static_cast<int>(p.key_b)), a.cols);
    (p.match ? m : n).push_back(d);
  }
  return vf::fpr_at_recall(m, n);
}

// A seeded standard normal deviate (Box-Muller on uniform01, the same on every platform).
double normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - vf::uniform01(rng), u2 = vf::uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

}  // namespace

TEST_CASE("ldahash: the compiled-in models are the learner's, and the extractor names them", "[features][learned]") {
  for (const char* variant : {"lda", "dif"}) {
    const vf::LdaHashModel& m = vf::ldahash_model(variant);
    CHECK(vf::ldahash_hash(m.projection, m.threshold) == m.hash);
    CHECK(vf::ldahash_model_name(m) == std::string("ldahash-") + variant + "-128");
    // A projection, not the bootstrap identity: no row is a unit vector.
    int unit_rows = 0;
    for (int i = 0; i < vf::kLdaHashBits; ++i) {
      int nonzero = 0;
      for (int j = 0; j < vf::kSiftDims; ++j) nonzero += m.projection[i * vf::kSiftDims + j] != 0.0f;
      unit_rows += nonzero <= 1;
    }
    CHECK(unit_rows == 0);
  }
  CHECK_THROWS_AS(vf::ldahash_model("pca"), vpr::UsageError);

  const vf::Extractor lda = make("ldahash");
  CHECK(lda.bits() == 128);
  CHECK(lda.detector() == "sift");
  const std::string hash = vf::hash_hex(vf::ldahash_model("lda").hash);
  CHECK(lda.header().descriptor == "ldahash-lda-128." + hash.substr(0, 8));
  CHECK(lda.parameters()["model"]["name"] == "ldahash-lda-128");
  CHECK(lda.parameters()["model"]["fnv1a64"] == hash);
  const vf::Extractor dif = make("ldahash:variant=dif");
  CHECK_FALSE(dif.header().same_layout(lda.header()));
  CHECK_THROWS_AS(make("ldahash:variant=pca"), vpr::UsageError);
  CHECK_THROWS_AS(make("ldahash:bits=64"), vpr::UsageError);

  // extract() describes exactly keypoints() with LDAHash of their SIFT vectors.
  const cv::Mat gray = vf::load_gray(ukbench_path(40));
  const vpr::ImageRecord r = lda.extract(gray);
  std::vector<cv::KeyPoint> k = lda.keypoints(gray);
  REQUIRE(r.size() == k.size());
  REQUIRE(r.size() == 1000);
  cv::Mat sift;
  vf::ldahash_sift()->compute(gray, k, sift);
  REQUIRE(sift.rows == static_cast<int>(r.size()));
  std::size_t same = 0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    std::uint8_t bits[16];
    vf::ldahash_bits(vf::ldahash_model("lda"), sift.ptr<float>(static_cast<int>(i)), bits);
    const auto* stored = reinterpret_cast<const std::uint8_t*>(r.descriptors.row(i));
    same += std::equal(bits, bits + 16, stored) && r.keypoints[i].x == k[i].pt.x;
  }
  CHECK(same == r.size());
}

TEST_CASE("ldahash: FPR at 95% recall on held-apart patch pairs beats SIFT randomly projected to 128 bits",
          "[features][learned]") {
  const vf::Extractor lda = make("ldahash");
  // The learner's transformations, another seed.
  const vf::PatchPairs pairs = held_apart_pairs(lda, vf::ldahash_sampling(), 2, 2026);
  const std::size_t matches = pairs.matches();
  REQUIRE(matches >= 3000);

  const cv::Ptr<cv::SIFT> sift = vf::ldahash_sift();
  std::vector<cv::Mat> vectors(pairs.views.size());
  for (std::size_t v = 0; v < pairs.views.size(); ++v) {
    std::vector<cv::KeyPoint> k = pairs.views[v].keypoints;
    sift->compute(pairs.views[v].image, k, vectors[v]);
    REQUIRE(vectors[v].rows == static_cast<int>(pairs.views[v].keypoints.size()));
  }

  auto codes_of = [&](const vf::LdaHashModel& model) {
    std::vector<cv::Mat> codes(vectors.size());
    for (std::size_t v = 0; v < vectors.size(); ++v) {
      codes[v] = cv::Mat::zeros(vectors[v].rows, 16, CV_8U);
      for (int r = 0; r < vectors[v].rows; ++r)
        vf::ldahash_bits(model, vectors[v].ptr<float>(r), codes[v].ptr<std::uint8_t>(r));
    }
    return codes;
  };

  // The paper's baseline: a seeded Gaussian 128 x 128 projection, each bit thresholded at the median
  // of its projections over these very descriptors (which can only help the baseline).
  static vf::LdaHashModel random{};
  random.variant = "random";
  std::mt19937_64 rng(12);
  for (float& p : random.projection) p = static_cast<float>(normal(rng));
  for (int i = 0; i < vf::kLdaHashBits; ++i) {
    std::vector<double> values;
    for (const cv::Mat& m : vectors)
      for (int r = 0; r < m.rows; ++r) {
        double s = 0;
        for (int j = 0; j < vf::kSiftDims; ++j)
          s += static_cast<double>(random.projection[i * vf::kSiftDims + j]) * static_cast<double>(m.at<float>(r, j));
        values.push_back(s);
      }
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2), values.end());
    random.threshold[i] = static_cast<float>(values[values.size() / 2]);
  }

  std::vector<double> m, n;
  for (const auto& p : pairs.pairs) {
    const double d = cv::norm(vectors[p.view_a].row(static_cast<int>(p.key_a)),
                              vectors[p.view_b].row(static_cast<int>(p.key_b)), cv::NORM_L2);
    (p.match ? m : n).push_back(d);
  }
  const double fpr_sift = vf::fpr_at_recall(m, n);
  const double fpr_random = fpr95(pairs, codes_of(random));
  const double fpr_lda = fpr95(pairs, codes_of(vf::ldahash_model("lda")));
  const double fpr_dif = fpr95(pairs, codes_of(vf::ldahash_model("dif")));
  std::printf(
      "held-apart patch pairs (ukbench 40-55 x 2 warps): %zu matches, %zu non-matches; FPR95: SIFT (L2, float) %.4f, "
      "SIFT random projection 128 bits (median thresholds) %.4f, ldahash-lda-128 %.4f, ldahash-dif-128 %.4f\n",
      matches, pairs.pairs.size() - matches, fpr_sift, fpr_random, fpr_lda, fpr_dif);
  // Measured: SIFT 0.0239, random 0.0285, lda 0.0276, dif 0.0405 (docs/descriptors.md). The LDA
  // model (the default) must beat the paper's baseline; DIF does not here and is only reported.
  CHECK(fpr_lda < fpr_random);
  CHECK(fpr_dif < 2 * fpr_random);
  // Learned 128 bits come within a small factor of the float SIFT they are made from.
  CHECK(fpr_lda < 1.5 * fpr_sift);
}

TEST_CASE("binboost: gradient energy by orientation on known patches", "[features][learned]") {
  // Ramps: the Sobel gradient is the same everywhere, so a rectangle's energy lies along one axis,
  // or, between an axis and a diagonal, is shared as the gradient decomposes onto them: (2, 1) =
  // 1 x (1, 0) + sqrt 2 x (1, 1) / sqrt 2, so 256 : 362 (in units of 1/256).
  auto ramp = [](int dx, int dy) {
    cv::Mat m(80, 80, CV_8U);
    for (int y = 0; y < 80; ++y)
      for (int x = 0; x < 80; ++x)
        m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(128 + dx * (x - 40) + dy * (y - 40));  // 8..245
    return vf::smooth_exact(m);  // a ramp stays the same ramp
  };
  constexpr int P = vf::kBinBoostPatch;
  vf::BinBoostPatch p;
  p.compute(ramp(1, 0), 40, 40);  // brighter to the right: along 0 degrees
  CHECK(p.phi(0, 0, P, P, 0) == 1.0f);
  for (int e = 1; e < 8; ++e) CHECK(p.phi(3, 5, 20, 9, e) == 0.0f);
  // Orientations 8..15: normalised by the whole patch, so a rectangle's share of the patch's energy.
  CHECK(p.phi(3, 5, 20, 9, 8) == static_cast<float>(17.0 * 4.0 / (P * P)));
  CHECK(p.phi(3, 5, 20, 9, 9) == 0.0f);
  p.compute(ramp(0, -1), 40, 40);  // brighter upwards (y down): along 270 degrees
  CHECK(p.phi(0, 0, P, P, 6) == 1.0f);
  CHECK(p.phi(0, 0, P, P, 2) == 0.0f);
  p.compute(ramp(2, 1), 40, 40);  // between 0 and 45 degrees
  CHECK(p.phi(0, 0, P, P, 1) == static_cast<float>(362.0 / 618.0));
  CHECK(p.phi(10, 10, 12, 30, 0) == static_cast<float>(256.0 / 618.0));
  CHECK(p.phi(0, 0, P, P, 2) == 0.0f);
  p.compute(ramp(1, 1), 40, 40);  // exactly 45 degrees: all on the diagonal
  CHECK(p.phi(0, 0, P, P, 1) == 1.0f);
  p.compute(vf::smooth_exact(cv::Mat(80, 80, CV_8U, cv::Scalar(90))), 40, 40);  // flat: no energy, phi 0
  CHECK(p.phi(0, 0, P, P, 3) == 0.0f);
  CHECK(p.phi(0, 0, P, P, 11) == 0.0f);

  // One learner per bit over the whole patch, threshold 1/2, weight 1 (bit = phi <= 1/2) or -1.
  std::vector<vf::BinBoostWeak> weak;
  for (int k = 0; k < vf::kBinBoostBits; ++k)
    weak.push_back({0, 0, P, P, static_cast<std::uint8_t>(k % 8), 0.5f, k < 32 ? 1.0f : -1.0f});
  std::vector<float> bias(vf::kBinBoostBits, 0.0f);
  const vf::BinBoostModel model{vf::binboost_hash(weak, bias), 1, weak, bias};
  std::uint8_t bits[8];
  p.compute(ramp(1, 0), 40, 40);
  vf::binboost_bits(model, p, bits);
  // Bits 0..31: phi_e <= 1/2 for every e but 0 (bits 0, 8, 16, 24 clear); 32..63 the opposite.
  for (int k = 0; k < 4; ++k) CHECK(bits[k] == 0xFE);
  for (int k = 4; k < 8; ++k) CHECK(bits[k] == 0x01);
  // A bit is 1 only where its sum exceeds its bias: bit 1's sum is 1.
  bias[1] = 1.0f;
  vf::binboost_bits(vf::BinBoostModel{0, 1, weak, bias}, p, bits);
  CHECK(bits[0] == 0xFC);
  weak[3].threshold = 0.25f;
  CHECK(vf::binboost_hash(weak, bias) != model.hash);
}

TEST_CASE("binboost: the compiled-in model is the learner's, and the extractor names it", "[features][learned]") {
  const vf::BinBoostModel& m = vf::binboost_model();
  CHECK(vf::binboost_hash(m.weak, m.bias) == m.hash);
  REQUIRE(m.learners_per_bit >= 8);
  CHECK(m.weak.size() == static_cast<std::size_t>(vf::kBinBoostBits * m.learners_per_bit));
  for (const vf::BinBoostWeak& w : m.weak) {
    CHECK((w.x0 < w.x1 && w.x1 <= vf::kBinBoostPatch && w.y0 < w.y1 && w.y1 <= vf::kBinBoostPatch));
    CHECK(w.orientation < 2 * vf::kBinBoostOrientations);
  }

  const vf::Extractor bb = make("binboost");
  CHECK(bb.bits() == 64);
  CHECK(bb.detector() == "fast");
  const std::string hash = vf::hash_hex(m.hash);
  CHECK(bb.header().descriptor == "binboost-064." + hash.substr(0, 8));
  CHECK(bb.parameters()["model"]["name"] == "binboost-064");
  CHECK(bb.parameters()["model"]["fnv1a64"] == hash);
  CHECK_THROWS_AS(make("binboost:bits=128"), vpr::UsageError);

  // extract() describes exactly keypoints() with the bits of their patches.
  const cv::Mat gray = vf::load_gray(ukbench_path(41));
  const vpr::ImageRecord r = bb.extract(gray);
  const std::vector<cv::KeyPoint> k = bb.keypoints(gray);
  REQUIRE(r.size() == k.size());
  REQUIRE(r.size() == 1000);
  std::size_t same = 0, ones = 0;
  const cv::Mat smoothed = vf::smooth_exact(gray);
  for (std::size_t i = 0; i < r.size(); ++i) {
    int cx = 0, cy = 0;
    REQUIRE(vf::keypoint_pixel(k[i].pt, gray.size(), vf::kBinBoostBorder, vf::kBinBoostBorder - 1, cx, cy));
    vf::BinBoostPatch patch;
    patch.compute(smoothed, cx, cy);
    std::uint8_t bits[8];
    vf::binboost_bits(m, patch, bits);
    const auto* stored = reinterpret_cast<const std::uint8_t*>(r.descriptors.row(i));
    same += std::equal(bits, bits + 8, stored);
    for (const std::uint8_t b : bits) ones += static_cast<std::size_t>(std::popcount(static_cast<unsigned>(b)));
  }
  CHECK(same == r.size());
  // Not a constant code: between a fifth and four fifths of the bits are set.
  CHECK(ones > r.size() * 64 / 5);
  CHECK(ones < r.size() * 64 * 4 / 5);
  // Keypoints too near the border are dropped (kBinBoostBorder px from the left and top, one less
  // from the right and bottom).
  constexpr auto left = static_cast<float>(vf::kBinBoostBorder);
  const auto right = static_cast<float>(gray.cols - vf::kBinBoostBorder);
  std::vector<cv::KeyPoint> edge = {cv::KeyPoint(left - 0.6f, 40, 7), cv::KeyPoint(left, 40, 7),
                                    cv::KeyPoint(right, 40, 7), cv::KeyPoint(right + 0.6f, 40, 7),
                                    cv::KeyPoint(40, NAN, 7)};
  cv::Mat desc;
  vf::BinBoost::create()->compute(gray, edge, desc);
  REQUIRE(edge.size() == 2);
  CHECK(edge[0].pt.x == left);
  CHECK(edge[1].pt.x == right);
  REQUIRE(desc.rows == 2);
  // Two keypoints far apart get one patch each (extract() above computed bands): the same bits.
  for (int i = 0; i < 2; ++i) {
    vf::BinBoostPatch patch;
    patch.compute(smoothed, static_cast<int>(edge[static_cast<std::size_t>(i)].pt.x), 40);
    std::uint8_t bits[8];
    vf::binboost_bits(m, patch, bits);
    CHECK(std::equal(bits, bits + 8, desc.ptr<std::uint8_t>(i)));
  }
}

TEST_CASE("binboost: FPR at 95% recall on held-apart patch pairs beats BRIEF with 64 bits", "[features][learned]") {
  // BinBoost's keypoints (FAST threshold 10, 29 px from the borders): BRIEF (28 px) describes them all.
  static_assert(vf::kBinBoostBorder >= vf::kBriefBorder);
  vf::WarpSampling smp = vf::binboost_sampling();
  if (getenv("ROT")) smp.max_rotation_deg = atof(getenv("ROT"));
  if (getenv("SCALE")) smp.max_scale = atof(getenv("SCALE"));
  const vf::PatchPairs pairs = held_apart_pairs(make("binboost"), smp, 2, 2026);
  const std::size_t matches = pairs.matches();
  REQUIRE(matches >= 3000);
  std::vector<cv::Mat> brief64(pairs.views.size()), brief256(pairs.views.size()), binboost(pairs.views.size());
  for (std::size_t v = 0; v < pairs.views.size(); ++v) {
    std::vector<cv::KeyPoint> k = pairs.views[v].keypoints;
    vf::Brief::create(256)->compute(pairs.views[v].image, k, brief256[v]);
    REQUIRE(k.size() == pairs.views[v].keypoints.size());
    brief64[v] = brief256[v].colRange(0, 8).clone();  // BRIEF-64: the first 64 tests (BRIEF-n are prefixes)
    vf::BinBoost::create()->compute(pairs.views[v].image, k, binboost[v]);
    REQUIRE(binboost[v].rows == static_cast<int>(k.size()));
  }
  const double fpr_brief64 = fpr95(pairs, brief64), fpr_brief256 = fpr95(pairs, brief256),
               fpr_bb = fpr95(pairs, binboost);
  std::printf(
      "held-apart patch pairs (ukbench 40-55 x 2 warps, FAST keypoints): %zu matches, %zu non-matches; FPR95: "
      "BRIEF-64 %.4f, BRIEF-256 %.4f, binboost-064 %.4f\n",
      matches, pairs.pairs.size() - matches, fpr_brief64, fpr_brief256, fpr_bb);
  CHECK(fpr_bb < fpr_brief64);
}

TEST_CASE("fpr_at_recall: the threshold that keeps 95% of the matches", "[features][learned]") {
  std::vector<double> matches;
  for (int i = 1; i <= 20; ++i) matches.push_back(i);  // 95% of 20 = 19: threshold 19
  const std::vector<double> non = {0, 5, 18.5, 19, 19.5, 20, 30, 40};
  CHECK(vf::fpr_at_recall(matches, non) == Approx(4.0 / 8.0));
  CHECK(vf::fpr_at_recall(matches, non, 1.0) == Approx(6.0 / 8.0));
  CHECK_THROWS_AS(vf::fpr_at_recall({}, non), vpr::UsageError);
  CHECK_THROWS_AS(vf::fpr_at_recall(matches, non, 0.0), vpr::UsageError);
}

// BinBoost (Trzcinski, Christoudias, Fua, Lepetit, CVPR 2013): 64 bits, each a boosted combination
// of gradient-based weak learners over the keypoint's patch.
//
// A descriptor extractor (cv::Feature2D, compute only: it has no detector; vpr-extract pairs it with
// FAST, threshold 10, as the paper's benchmark did). Per keypoint:
//   * The patch: the 48 x 48 pixels at integer offsets [-24, 23] from the keypoint pixel (the
//     keypoint position rounded to the nearest pixel, floor(v + 0.5); its size and angle are ignored:
//     like BRIEF, the descriptor is neither rotation nor scale invariant, and FAST gives neither) of
//     the image smoothed as BRIEF smooths it (smooth_exact, image.hpp: Gaussian sigma 2, integers).
//   * Gradients: the 3 x 3 Sobel derivatives gx, gy of the smoothed image (integers, so every sum
//     below is exact and the descriptor is bit-identical on every machine).
//   * Gradient energy along orientation e = 0..7 (e x 45 degrees, image axes, y down): the gradient
//     decomposed onto the two orientations that bound it, an axis u and a diagonal (u + v) / sqrt 2,
//     with non-negative coefficients |major| - |minor| and sqrt 2 |minor| (soft binning), in units of
//     1/256 (sqrt 2 = 362 / 256). The pooled energy of a rectangle R of the patch is S_e(R), the sum
//     over R (integral images).
//   * Weak learner (R, e, T): phi = S_e(R) / sum_e' S_e'(R), the share of R's gradient energy along
//     e (the paper's), for e = 0..7; for e = 8..15, S_(e-8)(R) / the whole patch's energy (where in
//     the patch the energy along e-8 lies; the learner may use both kinds); 0 where the denominator is
//     0; computed as float(double / double). h = +1 if phi <= T, else -1.
//   * Bit k (k = 0..63) = 1 iff sum_j b_kj h_kj > bias_k over its d weak learners (weight-0 learners
//     skipped), the sum in double precision in the order j = 0..d-1; bit k is bit k % 8 (LSB first)
//     of byte k / 8.
// The weak learners (rectangles, orientations, thresholds), their weights b and the biases are the
// model: learned by tools/learn/learn_binboost.cpp by boosting on matching and non-matching patch pairs of
// the training images (models/README.md) and compiled in (models/binboost_064.inc). The model is named
// "binboost-064" and identified by the FNV-1a 64-bit hash of its little-endian data (per weak learner
// x0, y0, x1, y1, e as bytes, then T and b as float bits; then the biases); the extractor records both
// in the header.
// Keypoints whose patch, Sobel window and smoothing window do not fit in the image (closer than
// kBinBoostBorder = 29 px to the left or top border, 28 px to the right or bottom) or whose position
// is not finite are removed from `keypoints`; the rest keep their order and row r of `descriptors`
// belongs to keypoints[r]. compute() keeps no state: concurrent calls on one object are safe.
// Errors: vpr::UsageError.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/features/image.hpp>
#include <vpr/features/patch_pairs.hpp>

namespace vpr::features {

inline constexpr int kBinBoostBits = 64;
inline constexpr int kBinBoostPatch = 48;        // patch side in pixels
inline constexpr int kBinBoostOrientations = 8;  // e x 45 degrees (weak learners: 0..15, see above)
// Smallest distance from the keypoint pixel to the left/top border: the patch half, Sobel's radius
// and the smoothing's (image.hpp); to the right/bottom border one less.
inline constexpr int kBinBoostBorder = kBinBoostPatch / 2 + 1 + kSmoothRadius;

// One weak learner and its weight in its bit: R = [x0, x1) x [y0, y1) in patch coordinates (0..48).
struct BinBoostWeak {
  std::uint8_t x0, y0, x1, y1, orientation;
  float threshold;  // T
  float weight;     // b_kj
};

struct BinBoostModel {
  std::uint64_t hash;                  // FNV-1a 64 of the data as recorded by the learner (the tests check it)
  int learners_per_bit;                // d
  std::span<const BinBoostWeak> weak;  // bit k's learners at [k d, k d + d)
  std::span<const float> bias;         // bit k = 1 iff sum_j b_kj h_kj > bias[k]
};

// The compiled-in model.
const BinBoostModel& binboost_model();
inline std::string binboost_model_name() { return "binboost-064"; }
// FNV-1a 64 over every weak learner's x0, y0, x1, y1, orientation bytes, then threshold and weight
// as little-endian float bits, then the biases.
std::uint64_t binboost_hash(std::span<const BinBoostWeak> weak, std::span<const float> bias);

// The pooled gradient energies of keypoint patches: 8 orientation integral images and their sum over
// a region of the smoothed image, either one patch or a band holding many (BinBoost::compute), and
// the patch of one keypoint in it. Rectangle sums are exact integers, so a patch's phi is the same
// whatever region it was computed in.
class BinBoostPatch {
 public:
  static constexpr int kPlanes = kBinBoostOrientations + 1;  // 8 orientations and their sum
  // The patch around pixel (cx, cy) of smooth_exact(image) (image.hpp), which the caller has checked
  // with keypoint_pixel(pt, size, kBinBoostBorder, kBinBoostBorder - 1, cx, cy).
  void compute(const cv::Mat& smoothed, int cx, int cy);
  // The region of `width` x `height` pixels from (left, top), with no patch selected yet: the region
  // must lie in the bounding box of the patches of keypoint pixels checked as above.
  void compute_region(const cv::Mat& smoothed, int left, int top, int width, int height);
  // Selects the patch of keypoint pixel (cx, cy), which must lie in the last region computed.
  void select(int cx, int cy);
  // phi of rectangle [x0, x1) x [y0, y1) of the selected patch and orientation e (0..15), as the
  // weak learners compute it.
  float phi(int x0, int y0, int x1, int y1, int orientation) const;

 private:
  std::int64_t sum(int plane, int x0, int y0, int x1, int y1) const;
  // The integral images, interleaved: plane p of region pixel (x, y) at (y stride + x) kPlanes + p;
  // plane 8 is the total.
  std::vector<std::int64_t> integral_;
  int left_ = 0, top_ = 0, stride_ = 0;  // the region's origin in the image, its width + 1
  int at_ = 0;                           // the selected patch's top-left corner in integral_
};

// The 64 bits of one patch (8 bytes, LSB first) under `model`.
void binboost_bits(const BinBoostModel& model, const BinBoostPatch& patch, std::uint8_t* out);

// The transformations BinBoost is trained and tested under: WarpSampling's defaults (rotation within
// +-20 degrees: FAST patches have no orientation).
WarpSampling binboost_sampling();

class BinBoost : public cv::Feature2D {
 public:
  explicit BinBoost(const BinBoostModel& model);
  static cv::Ptr<BinBoost> create();

  using cv::Feature2D::compute;
  void compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) override;
  // Only useProvidedKeypoints = true is supported (no detector; the mask is ignored).
  void detectAndCompute(cv::InputArray image, cv::InputArray mask, std::vector<cv::KeyPoint>& keypoints,
                        cv::OutputArray descriptors, bool useProvidedKeypoints = false) override;

  int descriptorSize() const override { return kBinBoostBits / 8; }
  int descriptorType() const override { return CV_8U; }
  int defaultNorm() const override { return cv::NORM_HAMMING; }
  cv::String getDefaultName() const override { return "Feature2D.BinBoost"; }

  const BinBoostModel& model() const noexcept { return model_; }

 private:
  const BinBoostModel& model_;
};

}  // namespace vpr::features

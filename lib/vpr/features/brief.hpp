// BRIEF: Binary Robust Independent Elementary Features (Calonder, Lepetit, Strecha, Fua, ECCV 2010).
//
// A descriptor extractor (cv::Feature2D, compute only: it has no detector). Per keypoint:
//   * Smoothing: the paper's Gaussian, sigma 2, 9x9, applied to the whole image once per compute()
//     call. The kernel is separable with integer weights (the sampled Gaussian rounded to 1/256 per
//     axis: 7 17 32 46 52 46 32 17 7), accumulated in 32-bit integers and never rounded, so every
//     test compares exact sums and the descriptor is bit-identical on every machine.
//   * Patch S = 48: the test locations are integer offsets in [-24, 24] from the keypoint's pixel
//     (the keypoint position rounded to the nearest pixel, floor(v + 0.5); the sub-pixel part and the
//     keypoint's size and angle are ignored: BRIEF is neither rotation nor scale invariant).
//   * Locations: the paper's strategy G II, (x, y) i.i.d. N(0, S^2/25), clipped to the patch; the
//     512-pair table is data made by patterns/make_brief_pairs.py (fixed seed, see patterns/README.md).
//     BRIEF-128 and BRIEF-256 use the first 128 / 256 pairs, so they are prefixes of BRIEF-512.
//   * Bit i = 1 iff smoothed(p + (x1, y1)) < smoothed(p + (x2, y2)) for pair i; bit i is bit i % 8
//     (LSB first) of byte i / 8 (formats/descriptor-set.md sec. 1, OpenCV's byte layout).
// Keypoints whose patch plus the smoothing kernel does not fit in the image (closer than
// S/2 + 4 = 28 px to a border) or whose position is not finite are removed from `keypoints`; the
// rest keep their order and row r of `descriptors` belongs to keypoints[r].
// compute() keeps no state: concurrent calls on one object are safe. Errors: vpr::UsageError.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace vpr::features {

// One intensity test: offsets (x1, y1) and (x2, y2) from the keypoint pixel, in [-24, 24].
struct BriefPair {
  std::int8_t x1, y1, x2, y2;
};

inline constexpr int kBriefPatchSize = 48;  // S
inline constexpr int kBriefKernelSize = 9;  // smoothing window (Gaussian sigma 2)
inline constexpr int kBriefMaxPairs = 512;
// Smallest distance, in pixels, from the keypoint pixel to the image border: S/2 + kernel radius.
inline constexpr int kBriefBorder = kBriefPatchSize / 2 + kBriefKernelSize / 2;

// The 512 test locations (patterns/brief_pairs_512.inc), in bit order.
std::span<const BriefPair> brief_pairs() noexcept;

class Brief : public cv::Feature2D {
 public:
  // bits: 128, 256 or 512 (n_d in the paper); anything else throws vpr::UsageError.
  explicit Brief(int bits = 256);
  static cv::Ptr<Brief> create(int bits = 256);

  using cv::Feature2D::compute;  // keep the multi-image overload visible
  void compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) override;
  // Only useProvidedKeypoints = true is supported (BRIEF has no detector; the mask is ignored).
  void detectAndCompute(cv::InputArray image, cv::InputArray mask, std::vector<cv::KeyPoint>& keypoints,
                        cv::OutputArray descriptors, bool useProvidedKeypoints = false) override;

  int descriptorSize() const override { return bits_ / 8; }  // bytes
  int descriptorType() const override { return CV_8U; }
  int defaultNorm() const override { return cv::NORM_HAMMING; }
  cv::String getDefaultName() const override { return "Feature2D.BRIEF"; }

  int bits() const noexcept { return bits_; }

 private:
  int bits_;
};

}  // namespace vpr::features

// FREAK: Fast Retina Keypoint (Alahi, Ortiz, Vandergheynst, CVPR 2012).
//
// A descriptor extractor (cv::Feature2D, compute only: it has no detector), 512 bits per keypoint.
//
// Retinal pattern (freak_pattern(), in units of the pattern radius): 43 receptive fields, 7 rings of
// 6 fields plus one at the centre. Ring k = 0 (outermost) .. 6 (innermost) has radius
// r_k = 0.625 * 0.72^k and its fields sit at angles 60 m degrees (even k) or 60 m + 30 degrees (odd k):
// alternate rings are rotated by 30 degrees. Radii shrink geometrically (a log-polar layout, dense in
// the centre) and every field's Gaussian has sigma_k = 0.6 r_k, so neighbouring fields on a ring
// (0.6 + 0.6 > 1 chord) and on adjacent rings overlap as in the paper's Fig. 4; the centre field has
// sigma = 0.6 * 0.72 * r_6. The outermost fields reach radius r_0 + sigma_0 = 1.
// Field index: 6 k + m for ring k, point m; the centre is 42.
//
// Field value: the mean of the image over an axis-aligned box of side 2 sigma (in pixels, at least
// one pixel) centred on the field, an approximation of the paper's Gaussian smoothing. The mean is
// exact for fractional box positions and sizes: the integral image of a piecewise-constant image is
// bilinear inside each pixel, so it is sampled bilinearly at the four corners (16 reads per field).
//
// Scale: one pattern radius is `pattern_scale` pixels times keypoint.size / 7 when scale_normalized
// (7 = the size OpenCV's FAST gives every keypoint: the default makes the pattern a disc of radius
// 22 px around a FAST keypoint, comparable with BRIEF's 48 px patch), or `pattern_scale` pixels
// whatever the size otherwise. The scale is continuous (no octave quantisation).
//
// Orientation (orientation_normalized): the paper's local gradient over 45 pairs symmetric about the
// centre: in each of the 5 outer rings the 9 long pairs (3 diametrically opposite, 6 separated by
// 120 degrees). O = 1/45 sum (I(a) - I(b)) (P_a - P_b) / |P_a - P_b| over the unrotated pattern;
// theta = atan2(O_y, O_x) (image axes, y down); keypoint.angle is set to theta in degrees, [0, 360),
// whatever it was on input; the pattern is then rotated by theta and sampled again.
// Without orientation_normalized the pattern is not rotated and keypoint.angle is left unchanged.
//
// Bits: bit k = 1 iff I(a_k) - I(b_k) > 1e-6 (a tolerance far above rounding noise, so that equal
// fields give 0 on every translate of the image) for the k-th learned pair (a_k, b_k) of
// freak_pairs(); bit k is bit k % 8 (LSB first) of byte k / 8. The 512 pairs were learned as in the
// paper (variance order, then greedy decorrelation) by tools/learn/learn_freak_pairs.cpp from
// freak_all_pairs() on training images; the table is compiled in (patterns/freak_pairs_512.inc).
//
// Keypoints whose pattern (for any rotation) does not fit in the image, or whose position is not
// finite, are removed from `keypoints`; the rest keep their order, row r of the output belongs to
// keypoints[r]. compute() keeps no state: concurrent calls on one object are safe.
// Errors: vpr::UsageError (bad image type, bad parameter, keypoint size <= 0 with scale_normalized).
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace vpr::features {

inline constexpr int kFreakRings = 7;
inline constexpr int kFreakFields = 43;     // 7 x 6 + centre
inline constexpr int kFreakAllPairs = 903;  // 43 * 42 / 2
inline constexpr int kFreakBits = 512;
inline constexpr int kFreakOrientationPairs = 45;
inline constexpr float kFreakReferenceSize = 7.0f;  // keypoint.size at which one unit = pattern_scale px

// One receptive field of the unit pattern: centre (x, y) and Gaussian sigma, in pattern radii.
struct FreakField {
  double x, y, sigma;
};
// One bit: 1 iff field a is brighter than field b.
struct FreakPair {
  std::uint8_t a, b;
};

struct FreakParams {
  bool orientation_normalized = true;
  bool scale_normalized = true;
  float pattern_scale = 22.0f;  // pixels per pattern radius (at keypoint.size 7 if scale_normalized)
};

// The 43 receptive fields of the unit pattern, by field index.
std::span<const FreakField> freak_pattern() noexcept;
// The 45 orientation pairs (field indices).
std::span<const FreakPair> freak_orientation_pairs() noexcept;
// The 512 learned pairs, in bit order (a > b for every pair).
std::span<const FreakPair> freak_pairs() noexcept;
// Column of the pair (a, b), a > b, in freak_all_pairs(): a (a - 1) / 2 + b. Throws UsageError otherwise.
int freak_pair_index(int a, int b);

// All 903 comparisons per keypoint, by exactly the code of Freak::compute() (border rule,
// orientation, rotated and scaled sampling): row r has bit freak_pair_index(a, b) = 1 iff field a is
// brighter than field b, packed like a descriptor (903 bits in 113 bytes, padding bits 0), CV_8U.
// Removes keypoints and sets angles exactly as compute() does. This is what the pairs are learned from.
cv::Mat freak_all_pairs(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, const FreakParams& params = {});

class Freak : public cv::Feature2D {
 public:
  // Throws UsageError unless pattern_scale is finite and > 0.
  explicit Freak(bool orientation_normalized = true, bool scale_normalized = true, float pattern_scale = 22.0f);
  explicit Freak(const FreakParams& params);
  static cv::Ptr<Freak> create(bool orientation_normalized = true, bool scale_normalized = true,
                               float pattern_scale = 22.0f);

  using cv::Feature2D::compute;  // keep the multi-image overload visible
  void compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) override;
  // Only useProvidedKeypoints = true is supported (FREAK has no detector; the mask is ignored).
  void detectAndCompute(cv::InputArray image, cv::InputArray mask, std::vector<cv::KeyPoint>& keypoints,
                        cv::OutputArray descriptors, bool useProvidedKeypoints = false) override;

  int descriptorSize() const override { return kFreakBits / 8; }  // bytes
  int descriptorType() const override { return CV_8U; }
  int defaultNorm() const override { return cv::NORM_HAMMING; }
  cv::String getDefaultName() const override { return "Feature2D.FREAK"; }

  const FreakParams& params() const noexcept { return params_; }

 private:
  FreakParams params_;
};

}  // namespace vpr::features

// LDAHash (Strecha, Bronstein, Bronstein, Fua, PAMI 2012): SIFT descriptors mapped to 128 bits by a
// learned affine projection and thresholds, bit i = 1 iff p_i . x > t_i.
//
// A descriptor extractor (cv::Feature2D, compute only). Per keypoint:
//   * x: OpenCV 4.6's SIFT descriptor of the keypoint (cv::SIFT, default parameters: 4x4 cells of 8
//     orientation bins, normalised, clipped at 0.2, renormalised, times 512 and saturated to 0..255),
//     128 values, computed by cv::SIFT::compute on the given keypoints (keypoints from SIFT's own
//     detector carry the octave and scale SIFT describes them at), or, by detectAndCompute without
//     provided keypoints, in SIFT's own detection pass (the same vectors, one scale space);
//   * bit i (i = 0..127) = 1 iff sum_j P[i][j] x[j] > t[i], the sum in double precision in the
//     order j = 0..127 (so the bit is the same on every machine with IEEE doubles); bit i is bit
//     i % 8 (LSB first) of byte i / 8.
// P (128 x 128) and t are the model: learned by tools/learn/learn_ldahash.cpp from matching and
// non-matching SIFT pairs of the training images (models/README.md) and compiled in
// (models/ldahash_128.inc), in two variants of the paper, each from a basis B of 128 directions:
//   "lda"  B = A Sigma_P^{-1/2}, A's rows the eigenvectors of Sigma_P^{-1/2} Sigma_N Sigma_P^{-1/2}
//          (largest eigenvalue first): the directions with the largest ratio of non-match to
//          match variance of the difference x - x' (the paper's LDA);
//   "dif"  B's rows the eigenvectors of Sigma_N - alpha Sigma_P (largest first): the largest
//          difference of those variances (the paper's DIF);
// Sigma_P = E[(x - x')(x - x')^T] over matching pairs, Sigma_N the same over non-matching pairs.
// P is either B itself (the paper) or G B_k, 128 seeded Gaussian combinations of the k most
// discriminative directions; t[i] is the paper's rule (minimise the share of matches whose bit i
// differs plus the share of non-matches whose bit i agrees) or the median; the learner keeps the
// candidate with the lowest training FPR at 95% recall and records which (models/README.md).
// A model is named "ldahash-<variant>-128" and identified by the FNV-1a 64-bit hash of its
// little-endian float data (P row by row, then t); the extractor records both in the header.
// Keypoints are never removed; row r belongs to keypoints[r]. The model is read-only; each object
// owns a cv::SIFT, so concurrent callers use one object each (as the Extractor's pool does).
// Errors: vpr::UsageError.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/features/patch_pairs.hpp>

namespace vpr::features {

inline constexpr int kLdaHashBits = 128;
inline constexpr int kSiftDims = 128;

struct LdaHashModel {
  const char* variant;  // "lda" or "dif"
  std::uint64_t hash;   // FNV-1a 64 of the data as recorded by the learner (checked by the tests)
  float projection[kLdaHashBits * kSiftDims];  // row i = p_i
  float threshold[kLdaHashBits];
};

// The compiled-in model of a variant ("lda" or "dif"); throws UsageError for another name.
const LdaHashModel& ldahash_model(const std::string& variant);
// "ldahash-lda-128" etc.
std::string ldahash_model_name(const LdaHashModel& model);
// FNV-1a 64 over the little-endian bytes of the projection (row by row) then the thresholds.
std::uint64_t ldahash_hash(const float* projection, const float* threshold);
// 16 hexadecimal digits.
std::string hash_hex(std::uint64_t hash);

// The 128 bits of one SIFT vector (16 bytes, LSB first).
void ldahash_bits(const LdaHashModel& model, const float* sift, std::uint8_t* out);

// The transformations LDAHash is trained and tested under: WarpSampling's defaults with any rotation
// (SIFT is rotation invariant).
WarpSampling ldahash_sampling();

// The SIFT extractor LDAHash describes with (cv::SIFT::create() with default parameters).
cv::Ptr<cv::SIFT> ldahash_sift();

class LdaHash : public cv::Feature2D {
 public:
  explicit LdaHash(const LdaHashModel& model);
  static cv::Ptr<LdaHash> create(const std::string& variant = "lda");

  using cv::Feature2D::compute;
  void compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) override;
  // Without useProvidedKeypoints: SIFT's detector and descriptor in one pass (cv::SIFT::detectAndCompute).
  void detectAndCompute(cv::InputArray image, cv::InputArray mask, std::vector<cv::KeyPoint>& keypoints,
                        cv::OutputArray descriptors, bool useProvidedKeypoints = false) override;

  int descriptorSize() const override { return kLdaHashBits / 8; }
  int descriptorType() const override { return CV_8U; }
  int defaultNorm() const override { return cv::NORM_HAMMING; }
  cv::String getDefaultName() const override { return "Feature2D.LDAHash"; }

  const LdaHashModel& model() const noexcept { return model_; }

 private:
  void bits(const float* sift, std::uint8_t* out) const;  // = ldahash_bits(model_, ...), faster
  const LdaHashModel& model_;
  cv::Ptr<cv::SIFT> sift_;
  std::vector<double> transposed_;  // P^T in double: column j of P at [j * 128, j * 128 + 128)
};

}  // namespace vpr::features

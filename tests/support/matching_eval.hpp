// Descriptor matching quality under known geometry (docs/descriptors.md, "How we know it works").
//
// An image and a second one related to it by a known 3x3 homography H (pixel coordinates of the
// first -> pixel coordinates of the second, OpenCV's convention: origin at the top-left pixel's
// centre). Both are described with one vpr::features::Extractor; every keypoint of the first image
// whose projection H(p) falls inside the second image is matched to its exact nearest neighbour
// (Hamming, brute force with the vpr::hamming kernels, ties to the lowest row) among the second
// image's descriptors. The match is correct if the matched keypoint lies within `tolerance_px` of
// H(p). precision = correct / matches.
//
// Two references come with every evaluation, on the same keypoints:
//   random_precision  the same matching with random bit strings of the same width instead of the
//                     descriptors (seeded): the chance level, about (keypoints near H(p)) / n2;
//   repeatable        how many of the counted keypoints have some second-image keypoint within the
//                     tolerance at all: the detector's share, a ceiling no descriptor can beat.
//
// Synthetic second images are made with vpr::features::warp_image (cv::warpPerspective, bilinear, black
// outside the first image, then an optional photometric change).
// Everything here throws (std::runtime_error / vpr errors), never prints.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/warp.hpp>

namespace vpr::test {

// The transformations and the warp live in the library (vpr/features/warp.hpp), shared with the
// patch pairs the learned descriptors are trained on.
using features::Photometric;
using features::read_homography;
using features::rotation_about_centre;
using features::scale_about_centre;
using features::Transformation;

// Named transformations for an image of `size`: "identity", "rot15", "rot30", "rot45",
// "scale0.7", "scale1.4", "blur2" (identity warp, sigma 2), "bright+40" (offset +40) and
// "gain0.7" (gain 0.7). Rotation 0 and scale 1.0 are "identity".
std::vector<Transformation> standard_transformations(cv::Size size);
// One of them by name; throws std::invalid_argument for an unknown name.
Transformation standard_transformation(cv::Size size, const std::string& name);

struct MatchingResult {
  std::size_t keypoints1 = 0;      // described keypoints of the first image
  std::size_t keypoints2 = 0;      // ... of the second
  std::size_t matches = 0;         // first-image keypoints whose projection lies inside the second image
  std::size_t correct = 0;         // of those, nearest neighbour within the tolerance of the projection
  std::size_t repeatable = 0;      // of those, some second-image keypoint within the tolerance
  std::size_t random_correct = 0;  // correct matches with random bit strings on the same keypoints
  double precision() const { return matches ? static_cast<double>(correct) / static_cast<double>(matches) : 0.0; }
  double random_precision() const {
    return matches ? static_cast<double>(random_correct) / static_cast<double>(matches) : 0.0;
  }
  double repeatability() const {
    return matches ? static_cast<double>(repeatable) / static_cast<double>(matches) : 0.0;
  }
  // Sums of counts (pooled over images: precision() of the sum is correct / matches overall).
  MatchingResult& operator+=(const MatchingResult& o);
};

struct EvalOptions {
  double tolerance_px = 3.0;
  std::uint64_t random_seed = 1;  // for the random bit strings
};

// Matches already extracted records: first -> second under H (second image of `second_size`).
MatchingResult evaluate_records(const ImageRecord& first, const ImageRecord& second, const cv::Matx33d& H,
                                cv::Size second_size, const EvalOptions& options = {});
// Extracts both images with `extractor` and matches them.
MatchingResult evaluate_pair(const features::Extractor& extractor, const cv::Mat& first, const cv::Mat& second,
                             const cv::Matx33d& H, const EvalOptions& options = {});
// evaluate_pair(extractor, gray, features::warp_image(gray, t), t.H).
MatchingResult evaluate(const features::Extractor& extractor, const cv::Mat& gray, const Transformation& t,
                        const EvalOptions& options = {});

// For each row of `queries`, the row of `rows` at the smallest Hamming distance (the lowest row
// among equals), with the active vpr::hamming kernel. Widths must agree; rows must not be empty.
std::vector<std::size_t> nearest_neighbours(const BitMatrix& queries, const BitMatrix& rows);
// `rows` strings of `bits` seeded uniform random bits (padding zero).
BitMatrix random_bits(std::size_t bits, std::size_t rows, std::uint64_t seed);

// A real image pair with its ground-truth homography.
struct ImagePair {
  cv::Mat first, second;  // 8-bit grayscale
  cv::Matx33d H;          // first-image pixel coordinates -> second-image pixel coordinates
};
// graf1.png -> graf3.png with H1to3p.xml (node "H13") from the folder `dir`
// (tests/data/opencv_graf_homography).
ImagePair graf_pair(const std::string& dir);

// Held-out ukbench image `index` (40..55 are not in FREAK's training set) under `data_dir`
// (tests/data), as grayscale via vpr::features::load_gray.
cv::Mat ukbench_image(const std::string& data_dir, int index);

}  // namespace vpr::test

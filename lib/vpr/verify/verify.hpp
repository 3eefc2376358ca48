// Geometric verification of a candidate place (docs/vpr-verify.md): the descriptors of a query image
// and a reference image are matched as mutual nearest neighbours, and a geometric model (homography,
// fundamental or essential matrix, affine map) is estimated robustly from the matched keypoints. The
// inlier count is the evidence a loop-closure detector accepts a place on (their defaults:
// DLoopDetector >= 12 fundamental-matrix inliers, ORB-SLAM about 20 Sim3 inliers, RTAB-Map 20).
//
// Matching goes through the Hamming kernels of vpr/core; estimation through OpenCV calib3d (its USAC
// framework, or classic RANSAC), seeded per pair so that results do not depend on which thread ran
// them. Nothing here prints; errors are vpr::Error subclasses.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/bits.hpp>
#include <vpr/core/descriptor_set.hpp>
#include <vpr/search/metric.hpp>

namespace vpr::verify {

// ---- matching -----------------------------------------------------------------------------------

struct MatchOptions {
  std::uint32_t threshold = 0;  // a match has distance <= threshold
  double ratio = 0;             // > 0: keep a match only if nearest < ratio x second nearest (Lowe)
  bool with_cues = false;       // false: the base descriptor bits only; true: the layout's full distance
};

struct Match {
  std::uint32_t query = 0;      // keypoint index in the query image
  std::uint32_t reference = 0;  // keypoint index in the reference image
  std::uint32_t distance = 0;
};

// Matches images of one descriptor layout. Packs a record once (pack), then matches packed records.
class Matcher {
 public:
  Matcher(const Header& layout, bool with_cues);

  // The length the threshold ratio applies to: base_bits, or the augmented length with cues.
  std::uint64_t distance_bits() const { return distance_bits_; }
  // The record's descriptors as the rows the matcher compares (FormatError if they do not fit).
  BitMatrix pack(const ImageRecord& record) const;
  // Mutual nearest neighbours within the threshold (ties to the lowest index in both directions),
  // with the ratio test if asked, in increasing query index. `scratch` is reused between calls.
  struct Scratch {
    std::vector<std::uint32_t> q_best, q_arg, r_best, r_arg, dist, tmp;
  };
  std::vector<Match> match(const BitMatrix& query, const BitMatrix& reference, const MatchOptions& options,
                           Scratch& scratch) const;

 private:
  Header layout_;
  search::Metric metric_;  // the layout's distance (with cues) and the kernel in use
  bool with_cues_;
  std::uint64_t distance_bits_;
};

// ---- geometric models ---------------------------------------------------------------------------

enum class Model { homography, fundamental, essential, affine };
enum class Estimator { usac, ransac };

// "homography" | "fundamental" | "essential" | "affine"; UsageError naming `what` otherwise.
Model parse_model(const std::string& text, const std::string& what);
std::string to_string(Model model);
Estimator parse_estimator(const std::string& text, const std::string& what);
std::string to_string(Estimator estimator);
// The fewest correspondences the model's minimal solver needs (4, 7, 5, 3).
std::size_t minimal_sample(Model model);

struct Camera {
  double fx = 0, fy = 0, cx = 0, cy = 0;
};
// "fx,fy,cx,cy" (parse_number's rules, fx and fy > 0); UsageError naming `what` otherwise.
Camera parse_camera(const std::string& text, const std::string& what);

struct ModelOptions {
  Model model = Model::homography;
  Estimator estimator = Estimator::usac;
  double inlier_px = 2.0;  // maximum reprojection (homography, affine) or epipolar (F, E) error, pixels
  double confidence = 0.99;
  int max_iterations = 500;
  std::optional<Camera> camera;  // essential: needed (UsageError otherwise)
};
// UsageError if the options cannot be used (ranges, essential without camera).
void check(const ModelOptions& options);

struct Estimate {
  std::size_t inliers = 0;
  std::vector<bool> inlier;                    // per correspondence
  std::optional<std::array<double, 9>> model;  // row-major 3x3 (affine: last row 0 0 1); none if failed
};

// Robust estimation of options.model from the correspondences query[k] -> reference[k]. The random
// generator is seeded with `seed` alone (OpenCV's USAC state, and its per-thread cv::theRNG() for
// RANSAC), so the result is a function of the inputs. Fewer correspondences than the minimal
// sample, or a degenerate set OpenCV finds no model for, give no model and 0 inliers.
Estimate estimate(const std::vector<std::array<float, 2>>& query, const std::vector<std::array<float, 2>>& reference,
                  const ModelOptions& options, std::uint64_t seed);

// The seed of the pair (query, reference) under the run's seed: a hash of the names and the seed,
// so that every pair gets its own, reproducible stream whatever order or thread verifies it.
std::uint64_t pair_seed(std::uint64_t seed, std::string_view query, std::string_view reference);

// ---- one verified pair --------------------------------------------------------------------------

enum class Score { inliers, fraction };  // inlier count, or inliers / query descriptors
Score parse_score(const std::string& text, const std::string& what);
std::string to_string(Score score);

struct Options {
  MatchOptions match;
  ModelOptions model;
  Score score = Score::inliers;
  std::uint64_t seed = 0;
  // Every option as JSON (the ranking's metadata and history record it).
  nlohmann::json to_json() const;
};

struct PairResult {
  std::size_t matches = 0;  // correspondences handed to the estimator
  Estimate estimate;
  double score = 0;
};

// Matches the packed descriptors of `query` and `reference` and estimates the model from their
// keypoints, seeded with pair_seed(options.seed, query.name, reference.name).
PairResult verify_pair(const Matcher& matcher, const ImageRecord& query, const BitMatrix& query_rows,
                       const ImageRecord& reference, const BitMatrix& reference_rows, const Options& options,
                       Matcher::Scratch& scratch);

}  // namespace vpr::verify

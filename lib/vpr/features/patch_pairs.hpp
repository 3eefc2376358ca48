// Matching and non-matching keypoint pairs from images under known transformations: the training
// data of the learned descriptors (LDAHash, BinBoost) and the patch-pair protocol of Brown & Winder
// (false positive rate at 95% recall) that evaluates them (docs/descriptors.md, "Learned descriptors").
//
// A *view pair* is an image A and an image B with a known homography H (A's pixel coordinates -> B's):
// either B = warp_image(A, T) for a seeded random transformation T (random_transformation), or a
// real pair with its ground truth (graf1 -> graf3). Keypoints are detected in both views by the
// caller's function (which must return only keypoints its descriptor can describe, strongest first).
// Then, for every keypoint a of A in order, with p = H(a) inside B:
//   * match: the keypoint b of B nearest to p, if it lies within `tolerance_px` of p, is not yet
//     taken by an earlier a, and, when both keypoints carry a scale and an orientation (size > 0,
//     angle >= 0, e.g. SIFT), agrees with the frame H predicts: |log(size_b / (s size_a))| <=
//     log(max_size_ratio), where s is the local scale of H at a (sqrt |det J|), and the angle of
//     b differs from the direction J (cos angle_a, sin angle_a) by at most max_angle_deg (J the
//     Jacobian of H at a, image axes, y down: OpenCV's keypoint angle convention);
//   * non-match: with every match, a random keypoint b' of B at a distance from p in
//     (negative_min_px, negative_max_px], drawn from the seeded generator: a different point of the
//     scene, but nearby (similar texture and light), so that non-matches are not trivially far apart.
//     A keypoint with no such neighbour gives no pair at all.
// At most max_matches_per_view matches are kept per view pair (the first found, i.e. the strongest
// keypoints of A). Everything is deterministic for the same images, options and seed.
// Errors: vpr::UsageError (bad options or images).
#pragma once

#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/core/progress.hpp>
#include <vpr/features/warp.hpp>

namespace vpr::features {

// Ranges of the seeded random transformations (uniform unless said otherwise).
struct WarpSampling {
  double max_rotation_deg = 20;   // rotation about the centre in [-max, max]
  double max_scale = 1.5;         // scale about the centre, log-uniform in [1/max, max]
  double max_perspective = 8e-4;  // H(2,0), H(2,1) in [-max, max] / px (about the centre)
  double max_shift_px = 20;       // translation in [-max, max] per axis
  double max_blur_sigma = 3.0;    // Gaussian blur sigma in [0, max]; below 0.3 no blur
  double max_gain = 1.5;          // gain log-uniform in [1/max, max]
  double max_offset = 40;         // offset in [-max, max]
  double max_noise_sigma = 8;     // additive Gaussian noise sigma in [0, max] grey levels
};

// A uniform double in [0, 1) from the top 53 bits of one draw (the same on every platform).
double uniform01(std::mt19937_64& rng);
// A random transformation of an image of `size`: rotation, scale and perspective about the centre,
// then a shift; the photometric change as sampled. Draws exactly 10 numbers from `rng`.
Transformation random_transformation(cv::Size size, const WarpSampling& sampling, std::mt19937_64& rng);

struct PairOptions {
  double tolerance_px = 3.0;
  double max_size_ratio = 1.5;
  double max_angle_deg = 30.0;
  double negative_min_px = 16.0;
  double negative_max_px = 80.0;
  std::size_t max_matches_per_view = 400;
};

// Detects keypoints in an image: only keypoints the descriptor can describe, strongest first.
using KeypointFn = std::function<std::vector<cv::KeyPoint>(const cv::Mat& gray)>;

struct PatchPairs {
  struct View {
    cv::Mat image;
    std::vector<cv::KeyPoint> keypoints;
  };
  struct Pair {
    std::uint32_t view_a, key_a, view_b, key_b;
    bool match;
  };
  std::vector<View> views;
  std::vector<Pair> pairs;
  std::size_t matches() const;
};

// Adds views A and B (with their keypoints) and their pairs to `out`; non-matches drawn from `rng`.
void add_view_pair(PatchPairs& out, const cv::Mat& a, const cv::Mat& b, const cv::Matx33d& H, const KeypointFn& detect,
                   const PairOptions& options, std::mt19937_64& rng);

// A real image pair with its ground-truth homography (first -> second).
struct RealPair {
  cv::Mat first, second;
  cv::Matx33d H;
};

// The patch pairs of a data set: every image against `views` random transformations of itself, in
// order, then every real pair. The transformations and one seed per view pair are drawn first from
// std::mt19937_64(seed) (per image, per view: the transformation's 10 numbers, then the view pair's
// seed; then one seed per real pair); each view pair then draws its non-matches from its own
// generator, so the result is the same for any number of threads. `detect` must be safe to call
// from several threads (Extractor::keypoints is). progress(done, total) counts view pairs.
PatchPairs make_patch_pairs(const std::vector<cv::Mat>& images, int views, const WarpSampling& sampling,
                            const std::vector<RealPair>& real, const KeypointFn& detect, const PairOptions& options,
                            std::uint64_t seed, unsigned threads, const ProgressFn& progress = {});

// The false positive rate at the distance threshold that accepts `recall` of the matches (Brown,
// Hua & Winder, PAMI 2011): d* = the smallest distance with at least ceil(recall * #matches)
// match distances <= d*; FPR = #non-match distances <= d* / #non-matches. Throws UsageError if
// either list is empty or recall is not in (0, 1].
double fpr_at_recall(std::vector<double> match_distances, const std::vector<double>& non_match_distances,
                     double recall = 0.95);

}  // namespace vpr::features

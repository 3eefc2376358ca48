// bench_verify: time per verified pair (vpr::verify, as vpr-verify runs it) at 1000 x 1000
// descriptors, one thread, matching and estimation separately, against cv::BFMatcher(NORM_HAMMING,
// crossCheck = true) plus the same estimator in the same run on the same data. Target: at most 1 ms
// per pair in all.
//
// The pairs are two views of a textured plane under a known homography (tests/support planar_pair):
// per image 1000 random 256-bit descriptors, of which `inliers` reappear where the homography puts
// them, `outliers` reappear at a random place, the rest are unrelated. Both matchers must find the
// same mutual pairs (the benchmark stops with exit status 1 otherwise). Estimation is measured for
// every model with USAC (vpr-verify's default) and RANSAC, on the correspondences of the matching.
//
// Times are the calling thread's CPU time (robust on a shared machine).
// Options: --pairs N (default 20), --inliers N (default 300), --outliers N (default 200).
//
// --loop [--top K]: instead, the loop sequence of real warped images (loop_sequence.hpp, 1000 ORB per
// frame): bf's incremental protocol (T = 24, minimum gap 24), then the K (default 10) best references
// of every frame verified with vpr-verify's defaults (fundamental matrix, USAC, score = inliers):
// max F1 and recall at 100% precision over the loop pairs before and after, and CPU ms per pair.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <time.h>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/core/hamming.hpp>
#include <vpr/core/number.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>
#include <vpr/verify/verify.hpp>

#include "loop_sequence.hpp"
#include "testdata.hpp"

namespace {

using namespace vpr;

double cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

cv::Mat to_cv(const ImageRecord& r) {
  cv::Mat m(static_cast<int>(r.size()), static_cast<int>(r.descriptors.row_bytes()), CV_8U);
  for (std::size_t k = 0; k < r.size(); ++k) r.descriptors.copy_row_bytes(k, m.ptr<std::uint8_t>(static_cast<int>(k)));
  return m;
}

[[noreturn]] void die(const std::string& what) {
  std::fprintf(stderr, "bench_verify: %s\n", what.c_str());
  std::exit(1);
}

std::size_t option(int argc, char** argv, const std::string& name, std::size_t fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (argv[i] == name) {
      const auto v = parse_number<std::size_t>(argv[i + 1]);
      if (!v || *v == 0) die(name + ": a positive integer, not " + argv[i + 1]);
      return *v;
    }
  return fallback;
}

// --loop: bf's ranking of the loop sequence re-scored by verification.
int loop_stage(std::size_t top) {
  const bench::LoopData data = bench::loop_scale_sequence();
  const std::vector<ImageRecord>& frames = data.sequence.images;
  search::QueryOptions options;
  options.threshold = search::threshold_from_ratio(0.1, data.sequence.header.augmented_bits());
  auto index = search::create_index("bf", data.sequence.header);
  bench::IncrementalRun run = bench::run_incremental(*index, frames, options, bench::kLoopGap);
  const bench::LoopQuality before = bench::loop_quality(data.truth, bench::kLoopGap, run.hits);

  const verify::Matcher matcher(data.sequence.header, false);
  verify::Options opt;
  opt.match.threshold = options.threshold;
  std::vector<BitMatrix> rows;
  for (const ImageRecord& f : frames) rows.push_back(matcher.pack(f));
  verify::Matcher::Scratch scratch;
  std::vector<std::vector<search::Hit>> verified(frames.size());
  std::size_t pairs = 0;
  const double t0 = cpu_seconds();
  for (std::size_t f = 0; f < frames.size(); ++f) {
    std::vector<search::Hit> hits = run.hits[f];
    search::rank_hits(hits, top);
    for (const search::Hit& h : hits) {
      const verify::PairResult r =
          verify::verify_pair(matcher, frames[f], rows[f], frames[h.image], rows[h.image], opt, scratch);
      verified[f].push_back({h.image, r.score, static_cast<std::uint32_t>(r.estimate.inliers)});
      ++pairs;
    }
  }
  const double seconds = cpu_seconds() - t0;
  const bench::LoopQuality after = bench::loop_quality(data.truth, bench::kLoopGap, verified);
  std::printf(
      "bench_verify --loop: %zu frames of the loop sequence (1000 ORB each), bf incremental protocol, T = %u, "
      "minimum gap %zu, %zu loop pairs; the %zu best references of each frame verified (fundamental, USAC, score = "
      "inliers), one thread\n",
      frames.size(), options.threshold, bench::kLoopGap, before.loop_pairs, top);
  std::printf("| ranking | max F1 | recall at 100%% precision |\n|---|---|---|\n");
  std::printf("| bf | %.3f | %.3f |\n", before.max_f1, before.recall_at_full_precision);
  std::printf("| bf + fundamental (top %zu) | %.3f | %.3f |\n", top, after.max_f1, after.recall_at_full_precision);
  std::printf("%zu pairs verified, %.3f CPU ms per pair\n", pairs,
              pairs > 0 ? 1e3 * seconds / static_cast<double>(pairs) : 0.0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  cv::setNumThreads(1);
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--loop") return loop_stage(option(argc, argv, "--top", 10));
  const std::size_t n_pairs = option(argc, argv, "--pairs", 20);
  test::PlanarPairShape shape;
  shape.h = {0.9, -0.2, 40, 0.15, 1.05, -20, 2e-4, -1e-4, 1};
  shape.inliers = option(argc, argv, "--inliers", 300);
  shape.outliers = option(argc, argv, "--outliers", 200);
  if (shape.inliers + shape.outliers > 1000) die("--inliers + --outliers must be at most 1000");
  shape.distractors = 1000 - shape.inliers - shape.outliers;
  shape.noise_px = 1.0;
  std::vector<test::PlanarPair> pairs;
  for (std::size_t p = 0; p < n_pairs; ++p) {
    shape.seed = 100 + p;
    pairs.push_back(test::planar_pair(shape));
  }
  const Header& header = pairs.front().header;
  const verify::Matcher matcher(header, false);
  verify::Options opt;
  opt.match.threshold = 24;  // ORB-256 at the paper's 10%
  std::vector<BitMatrix> q_rows, r_rows;
  std::vector<cv::Mat> q_cv, r_cv;
  for (const auto& p : pairs) {
    q_rows.push_back(matcher.pack(p.query));
    r_rows.push_back(matcher.pack(p.reference));
    q_cv.push_back(to_cv(p.query));
    r_cv.push_back(to_cv(p.reference));
  }
  std::printf(
      "bench_verify: %zu pairs of 1000 x 1000 descriptors (256 bits; %zu inliers, %zu outliers planted), "
      "one thread, CPU ms per pair; Hamming kernel %s\n\n",
      n_pairs, shape.inliers, shape.outliers, hamming::active().name);

  // Matching: the kernels' mutual nearest neighbours against BFMatcher with crossCheck.
  verify::Matcher::Scratch scratch;
  std::vector<std::vector<verify::Match>> matches(n_pairs);
  double t0 = cpu_seconds();
  for (int rep = 0; rep < 3; ++rep)
    for (std::size_t p = 0; p < n_pairs; ++p) matches[p] = matcher.match(q_rows[p], r_rows[p], opt.match, scratch);
  const double vpr_match = (cpu_seconds() - t0) / (3.0 * static_cast<double>(n_pairs));
  cv::BFMatcher bf(cv::NORM_HAMMING, true);
  std::vector<std::vector<cv::DMatch>> cv_matches(n_pairs);
  t0 = cpu_seconds();
  for (std::size_t p = 0; p < n_pairs; ++p) {
    std::vector<cv::DMatch> all;
    bf.match(q_cv[p], r_cv[p], all);
    for (const cv::DMatch& m : all)
      if (m.distance <= static_cast<float>(opt.match.threshold)) cv_matches[p].push_back(m);
  }
  const double cv_match = (cpu_seconds() - t0) / static_cast<double>(n_pairs);
  std::size_t total = 0;
  for (std::size_t p = 0; p < n_pairs; ++p) {
    if (matches[p].size() != cv_matches[p].size())
      die("pair " + std::to_string(p) + ": " + std::to_string(matches[p].size()) + " mutual matches, OpenCV " +
          std::to_string(cv_matches[p].size()));
    for (std::size_t k = 0; k < matches[p].size(); ++k)
      if (static_cast<int>(matches[p][k].query) != cv_matches[p][k].queryIdx ||
          static_cast<int>(matches[p][k].reference) != cv_matches[p][k].trainIdx)
        die("pair " + std::to_string(p) + ": match " + std::to_string(k) + " differs from OpenCV's");
    total += matches[p].size();
  }
  std::printf("matching (mutual nearest neighbours within %u, %.0f matches per pair on average)\n", opt.match.threshold,
              static_cast<double>(total) / static_cast<double>(n_pairs));
  std::printf("| matcher | ms per pair | ratio |\n|---|---|---|\n");
  std::printf("| vpr::verify::Matcher (%s) | %.3f | 1 |\n", hamming::active().name, 1e3 * vpr_match);
  std::printf("| cv::BFMatcher crossCheck | %.3f | %.1f |\n\n", 1e3 * cv_match, cv_match / vpr_match);

  // Estimation on the matched keypoints, each model with both estimators; seeds as vpr-verify's.
  std::printf("estimation (on the matches above; inliers: mean per pair, %zu planted)\n", shape.inliers);
  std::printf(
      "| model | estimator | ms per pair | inliers | vpr total ms | OpenCV total ms |\n|---|---|---|---|---|---|\n");
  for (const verify::Model model :
       {verify::Model::homography, verify::Model::fundamental, verify::Model::essential, verify::Model::affine}) {
    for (const verify::Estimator est : {verify::Estimator::usac, verify::Estimator::ransac}) {
      verify::ModelOptions mo;
      mo.model = model;
      mo.estimator = est;
      if (model == verify::Model::essential) mo.camera = verify::Camera{500, 500, 320, 240};
      std::vector<std::vector<std::array<float, 2>>> a(n_pairs), b(n_pairs);
      for (std::size_t p = 0; p < n_pairs; ++p)
        for (const verify::Match& m : matches[p]) {
          a[p].push_back({pairs[p].query.keypoints[m.query].x, pairs[p].query.keypoints[m.query].y});
          b[p].push_back({pairs[p].reference.keypoints[m.reference].x, pairs[p].reference.keypoints[m.reference].y});
        }
      std::size_t inliers = 0;
      t0 = cpu_seconds();
      for (std::size_t p = 0; p < n_pairs; ++p)
        inliers +=
            verify::estimate(a[p], b[p], mo, verify::pair_seed(0, pairs[p].query.name, std::to_string(p))).inliers;
      const double est_s = (cpu_seconds() - t0) / static_cast<double>(n_pairs);
      std::printf("| %s | %s | %.3f | %.0f | %.3f | %.3f |\n", verify::to_string(model).c_str(),
                  verify::to_string(est).c_str(), 1e3 * est_s,
                  static_cast<double>(inliers) / static_cast<double>(n_pairs), 1e3 * (vpr_match + est_s),
                  1e3 * (cv_match + est_s));
    }
  }
  return 0;
}

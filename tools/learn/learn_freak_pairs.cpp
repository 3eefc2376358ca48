// vpr-learn-freak-pairs: learns the 512 FREAK pairs (Alahi et al., CVPR 2012, sec. 4.2) and writes
// them as a C++ table (freak_pairs_512.inc) that lib/vpr/features/freak.cpp compiles in.
//
//   vpr-learn-freak-pairs -o OUTPUT [--fast-threshold 10] [--max-keypoints 1000] [--max-train 50000]
//                         [--seed 1] [--threshold-start 0.2] [--threshold-step 0.01] IMAGE...
//
// 1. Every image is read as grayscale; FAST (OpenCV, TYPE_9_16, non-maximum suppression) with the
//    given threshold; the strongest --max-keypoints by response are kept (ties: smaller y, then x).
// 2. vpr::features::freak_all_pairs() (the descriptor's own code: border rule, orientation, rotated
//    and scaled sampling) gives the 903 comparisons of every keypoint: the paper's matrix D.
// 3. If there are more than --max-train rows, a seeded random subset of that many is used (the
//    paper used about fifty thousand); with fewer, all are used and the seed plays no part.
// 4. Columns are ordered by |mean - 0.5| (highest variance first; ties by column). Constant columns
//    are dropped. Greedy selection: the first column is kept, then each next column is kept iff the
//    absolute value of its correlation (phi coefficient) with every kept column is below the
//    threshold, until 512 are kept. If fewer than 512 survive, the threshold is raised by the step and
//    the selection is redone from the start.
// 5. The 512 pairs are written in selection order, with a header saying how they were made.
// Progress goes to stderr. The output appears only when complete (vpr::io::ByteSink).
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "learner.hpp"
#include "vpr/core/error.hpp"
#include "vpr/features/freak.hpp"
#include "vpr/features/image.hpp"

namespace {

namespace vf = vpr::features;
using vpr::learn::fixed;

struct Options : vpr::learn::CommonLearnerOptions {
  int fast_threshold = 10;
  int max_keypoints = 1000;
  std::size_t max_train = 50000;
  double threshold_start = 0.2;
  double threshold_step = 0.01;
};

// FAST keypoints, the strongest `limit` by response, ties broken by position (deterministic).
std::vector<cv::KeyPoint> detect(const cv::Mat& gray, int threshold, int limit) {
  std::vector<cv::KeyPoint> keypoints;
  cv::FAST(gray, keypoints, threshold, true);
  std::stable_sort(keypoints.begin(), keypoints.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    if (a.response != b.response) return a.response > b.response;
    if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
    return a.pt.x < b.pt.x;
  });
  if (keypoints.size() > static_cast<std::size_t>(limit)) keypoints.resize(static_cast<std::size_t>(limit));
  return keypoints;
}

bool bit_of(const std::uint8_t* row, std::size_t bit) { return ((row[bit / 8] >> (bit % 8)) & 1u) != 0; }

struct Column {
  std::vector<std::uint64_t> words;
  std::uint64_t ones = 0;
};

struct Selection {
  std::vector<std::size_t> columns;  // selected all-pairs columns, in selection order
  double threshold = 0.0;
  int rounds = 0;
};

void learn(const vpr::cli::Tool& tool, const Options& opt) {
  const std::uint64_t seed = tool.common().seed;
  if (opt.images.empty()) throw vpr::UsageError("no training images given");
  if (!(opt.threshold_start > 0.0) || !(opt.threshold_step > 0.0))
    throw vpr::UsageError("--threshold-start and --threshold-step must be positive");

  // 1-2: the matrix D, one row of 903 comparisons per training keypoint.
  std::vector<std::vector<std::uint8_t>> rows;
  const std::size_t row_bytes = (vf::kFreakAllPairs + 7) / 8;
  std::size_t detected = 0;
  for (std::size_t i = 0; i < opt.images.size(); ++i) {
    const std::string& path = opt.images[i];
    const cv::Mat gray = vf::load_gray(path);
    std::vector<cv::KeyPoint> keypoints = detect(gray, opt.fast_threshold, opt.max_keypoints);
    detected += keypoints.size();
    const std::size_t before = keypoints.size();
    const cv::Mat bits = vf::freak_all_pairs(gray, keypoints);
    for (int r = 0; r < bits.rows; ++r) {
      const std::uint8_t* p = bits.ptr<std::uint8_t>(r);
      rows.emplace_back(p, p + row_bytes);
    }
    std::cerr << "[" << (i + 1) << "/" << opt.images.size() << "] " << path << ": " << before << " keypoints, "
              << keypoints.size() << " inside the pattern border\n";
  }
  if (rows.empty()) throw vpr::Error("no training keypoints");

  // 3: seeded subset (Fisher-Yates with std::mt19937_64, whose sequence the standard fixes).
  std::vector<std::size_t> order(rows.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  if (rows.size() > opt.max_train) {
    std::mt19937_64 rng(seed);
    for (std::size_t i = order.size() - 1; i > 0; --i) {
      const std::size_t j = static_cast<std::size_t>(rng() % (i + 1));
      std::swap(order[i], order[j]);
    }
    order.resize(opt.max_train);
    std::sort(order.begin(), order.end());
  }
  const std::size_t n = order.size();
  std::cerr << "training on " << n << " keypoints (" << detected << " detected in " << opt.images.size() << " images, "
            << rows.size() << " inside the border)\n";

  // 4: columns as bit vectors.
  const std::size_t words = (n + 63) / 64;
  std::vector<Column> columns(vf::kFreakAllPairs);
  for (Column& c : columns) c.words.assign(words, 0);
  for (std::size_t r = 0; r < n; ++r) {
    const std::uint8_t* row = rows[order[r]].data();
    for (std::size_t c = 0; c < columns.size(); ++c) {
      if (bit_of(row, c)) columns[c].words[r / 64] |= std::uint64_t{1} << (r % 64);
    }
  }
  for (Column& c : columns) {
    for (std::uint64_t w : c.words) c.ones += static_cast<std::uint64_t>(std::popcount(w));
  }
  const double dn = static_cast<double>(n);
  auto mean = [&](std::size_t c) { return static_cast<double>(columns[c].ones) / dn; };

  std::vector<std::size_t> candidates;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (columns[c].ones != 0 && columns[c].ones != n) candidates.push_back(c);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](std::size_t a, std::size_t b) { return std::abs(mean(a) - 0.5) < std::abs(mean(b) - 0.5); });
  std::cerr << candidates.size() << " non-constant columns of " << columns.size() << "\n";
  if (candidates.size() < static_cast<std::size_t>(vf::kFreakBits)) {
    throw vpr::Error("fewer than 512 non-constant comparisons: not enough training data");
  }

  // |phi| between every two candidate columns.
  const std::size_t m = candidates.size();
  std::vector<double> corr(m * m, 0.0);
  for (std::size_t i = 0; i < m; ++i) {
    const Column& a = columns[candidates[i]];
    const double na = static_cast<double>(a.ones);
    for (std::size_t j = 0; j < i; ++j) {
      const Column& b = columns[candidates[j]];
      std::uint64_t both = 0;
      for (std::size_t w = 0; w < words; ++w)
        both += static_cast<std::uint64_t>(std::popcount(a.words[w] & b.words[w]));
      const double nb = static_cast<double>(b.ones);
      const double phi = (dn * static_cast<double>(both) - na * nb) / std::sqrt(na * (dn - na) * nb * (dn - nb));
      corr[i * m + j] = corr[j * m + i] = std::abs(phi);
    }
    if ((i + 1) % 100 == 0 || i + 1 == m) std::cerr << "correlations: " << (i + 1) << "/" << m << " columns\r";
  }
  std::cerr << "\n";

  Selection sel;
  std::vector<std::size_t> kept;  // indices into candidates
  for (;;) {
    sel.threshold = opt.threshold_start + opt.threshold_step * static_cast<double>(sel.rounds);
    ++sel.rounds;
    kept.clear();
    for (std::size_t i = 0; i < m && kept.size() < static_cast<std::size_t>(vf::kFreakBits); ++i) {
      bool ok = true;
      for (std::size_t k : kept) {
        if (!(corr[i * m + k] < sel.threshold)) {
          ok = false;
          break;
        }
      }
      if (ok) kept.push_back(i);
    }
    std::cerr << "threshold " << fixed(sel.threshold, 2) << ": " << kept.size() << " pairs kept\n";
    if (kept.size() >= static_cast<std::size_t>(vf::kFreakBits)) break;
    if (sel.threshold > 1.0) throw vpr::Error("no threshold keeps 512 pairs");
  }
  for (std::size_t k : kept) sel.columns.push_back(candidates[k]);

  // Statistics of the selection.
  double max_dev = 0.0;
  double sum_dev = 0.0;
  for (std::size_t c : sel.columns) {
    max_dev = std::max(max_dev, std::abs(mean(c) - 0.5));
    sum_dev += std::abs(mean(c) - 0.5);
  }
  double max_corr = 0.0;
  double sum_corr = 0.0;
  std::size_t corr_count = 0;
  for (std::size_t i = 0; i < kept.size(); ++i) {
    for (std::size_t j = 0; j < i; ++j) {
      const double v = corr[kept[i] * m + kept[j]];
      max_corr = std::max(max_corr, v);
      sum_corr += v;
      ++corr_count;
    }
  }
  const std::size_t last = kept.back();  // rank of the last selected column among the candidates

  // Column -> (a, b).
  std::vector<vf::FreakPair> pair_of(vf::kFreakAllPairs);
  for (int a = 1; a < vf::kFreakFields; ++a) {
    for (int b = 0; b < a; ++b) {
      pair_of[static_cast<std::size_t>(vf::freak_pair_index(a, b))] = {static_cast<std::uint8_t>(a),
                                                                       static_cast<std::uint8_t>(b)};
    }
  }

  // 5: write.
  std::ostringstream out;
  const std::string& program = tool.name();
  out << "// FREAK pairs (Alahi et al., CVPR 2012, sec. 4.2), LEARNED. GENERATED - do not edit; remake it\n"
      << "// with the command below (see lib/vpr/features/patterns/README.md).\n"
      << "// Made by " << program << " (tools/learn/learn_freak_pairs.cpp):\n"
      << "//   " << program << " -o " << opt.output << " --fast-threshold " << opt.fast_threshold << " --max-keypoints "
      << opt.max_keypoints << " --max-train " << opt.max_train << " --seed " << seed << " --threshold-start "
      << fixed(opt.threshold_start, 2) << " --threshold-step " << fixed(opt.threshold_step, 2) << " IMAGE...\n";
  vpr::learn::write_image_list(out, opt.images);
  out << "// Keypoints: FAST threshold " << opt.fast_threshold << ", strongest " << opt.max_keypoints
      << " per image: " << detected << " detected, " << rows.size() << " inside the pattern border, " << n
      << " used for training.\n"
      << "// Descriptor parameters: orientation_normalized, scale_normalized, pattern_scale 22 (FreakParams{}).\n"
      << "// " << m << " of " << vf::kFreakAllPairs << " comparisons non-constant; ordered by |mean - 0.5|;"
      << " greedy |phi| < threshold:\n"
      << "// final correlation threshold " << fixed(sel.threshold, 2) << " (" << sel.rounds << " round(s) from "
      << fixed(opt.threshold_start, 2) << " in steps of " << fixed(opt.threshold_step, 2) << "); the 512th pair"
      << " was candidate " << (last + 1) << " of " << m << ".\n"
      << "// Selected: |mean - 0.5| mean " << fixed(sum_dev / static_cast<double>(kept.size()), 4) << ", max "
      << fixed(max_dev, 4) << "; |phi| between selected pairs mean "
      << fixed(sum_corr / static_cast<double>(corr_count), 4) << ", max " << fixed(max_corr, 4) << ".\n"
      << "// One pair per line, in bit order: {a, b}: bit = 1 iff field a is brighter than field b;"
      << " the comment is the training mean.\n";
  for (std::size_t c : sel.columns) {
    const vf::FreakPair& p = pair_of[c];
    out << "{" << static_cast<int>(p.a) << ", " << static_cast<int>(p.b) << "},  // " << fixed(mean(c), 4) << "\n";
  }

  vpr::learn::write_table(opt.output, out.str());
  std::cerr << sel.columns.size() << " pairs, correlation threshold " << fixed(sel.threshold, 2) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  vpr::cli::Tool tool(
      "vpr-learn-freak-pairs",
      "Learns the 512 FREAK pairs and writes them as a C++ table (lib/vpr/features/patterns/README.md)");
  Options o;
  CLI::App& app = tool.app();
  vpr::learn::add_learner_options(tool, o, 1, 1);
  vpr::learn::add_bounded(app, "--fast-threshold", o.fast_threshold, "FAST threshold of the training keypoints", 1,
                          255);
  vpr::learn::add_bounded(app, "--max-keypoints", o.max_keypoints, "strongest keypoints per image", 1, 10000000);
  vpr::learn::add_bounded(app, "--max-train", o.max_train, "training keypoints at most (a seeded subset)",
                          std::size_t{1}, std::size_t{100000000});
  app.add_option("--threshold-start", o.threshold_start, "first correlation threshold of the greedy selection")
      ->capture_default_str();
  app.add_option("--threshold-step", o.threshold_step, "raise of the threshold per round")->capture_default_str();
  return tool.run(argc, argv, [&] { learn(tool, o); });
}

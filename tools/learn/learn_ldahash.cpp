// vpr-learn-ldahash: learns the LDAHash-128 models (Strecha et al., PAMI 2012) of both variants, LDA
// and DIF, and writes them as the C++ table ldahash_128.inc that lib/vpr/features/ldahash.cpp
// compiles in (models/README.md says how the committed table was made).
//
//   vpr-learn-ldahash -o OUTPUT [--seed 1] [--views 3] [--max-keypoints 600] [--alpha 1]
//                     [--regularization 0.001] [-t 2] [--pair FIRST SECOND HOMOGRAPHY NODE]... IMAGE...
//
// 1. Patch pairs (vpr/features/patch_pairs.hpp): every IMAGE against --views seeded random
//    transformations of itself (vf::ldahash_sampling(): any rotation, scale, perspective, shift, blur,
//    gain, offset, noise), plus every real --pair with its homography; keypoints and their order are
//    exactly vpr-extract's (`-d ldahash -n --max-keypoints`: SIFT, strongest first); matches by
//    position, scale and orientation, one random non-match per match.
// 2. SIFT vectors x of both keypoints of every pair (the descriptor's own cv::SIFT).
// 3. Sigma_P, Sigma_N: mean (x - x')(x - x')^T over matches / non-matches, in double; Sigma_P gets
//    --regularization x trace / 128 added to its diagonal. Two bases of 128 directions, the most
//    discriminative first (cv::eigen, Jacobi: deterministic):
//    LDA: B = A Sigma_P^{-1/2}, A = eigenvectors of Sigma_P^{-1/2} Sigma_N Sigma_P^{-1/2}, largest first.
//    DIF: B = eigenvectors of Sigma_N - alpha Sigma_P, largest first.
// 4. Candidate projections per variant: the paper's P = B (all 128 directions), and P = G_k B_k for
//    k = 64, 48, 32 (B_k its first k rows, G_k the first k columns of a seeded 128 x 128 Gaussian
//    matrix: 128 random hyperplanes in the k most discriminative directions; at 128 bits from 128
//    dimensions the paper's projection has to use every direction, the useless ones too). Each row's
//    sign is fixed so that its largest-magnitude entry is positive. Thresholds t_i: the paper's rule
//    (of 1023 candidates, the quantiles k/1024 of the projections of both ends of every pair, the one
//    minimising (matches whose bit differs) / #matches + (non-matches whose bit agrees) /
//    #non-matches, ties to the smaller) or, for the mixed projections also, the median. The
//    candidate with the lowest FPR at 95% recall on the training pairs is kept (ties: the earlier).
// 5. Written as float hexadecimal literals (exact), each model with its FNV-1a hash, and a header
//    with the command, the data and every candidate's training FPR at 95% recall.
// --evaluate IMAGE (repeatable) is a diagnostic: it prints each candidate's FPR95 on patch pairs of
// those images too; nothing of them enters the model or the output. Output bytes do not depend on -t.
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <functional>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "learner.hpp"
#include "vpr/cli/tool.hpp"
#include "vpr/core/error.hpp"
#include "vpr/core/parallel.hpp"
#include "vpr/features/extractor.hpp"
#include "vpr/features/image.hpp"
#include "vpr/features/ldahash.hpp"
#include "vpr/features/patch_pairs.hpp"
#include "vpr/features/warp.hpp"
#include "vpr/io/byte_io.hpp"

namespace {

namespace vf = vpr::features;
constexpr int kD = vf::kSiftDims;
constexpr int kB = vf::kLdaHashBits;

struct Options : vpr::learn::CommonLearnerOptions {
  int views = 3;
  int max_keypoints = 600;
  double alpha = 1.0;
  double regularization = 1e-3;
  std::vector<std::string> evaluate;    // diagnostic only: never enters the model
  std::vector<std::string> pair_words;  // --pair, four words each
};

using vpr::learn::fixed;
using vpr::learn::hex_float;

// Symmetric inverse square root through the eigen decomposition.
cv::Mat inverse_sqrt(const cv::Mat& s) {
  cv::Mat values, vectors;
  cv::eigen(s, values, vectors);
  cv::Mat d = cv::Mat::zeros(s.rows, s.cols, CV_64F);
  for (int i = 0; i < s.rows; ++i) d.at<double>(i, i) = 1.0 / std::sqrt(std::max(values.at<double>(i), 1e-12));
  return vectors.t() * d * vectors;
}

// Rows of `p` as floats, each with its largest-magnitude entry positive.
std::vector<float> rows_of(const cv::Mat& p) {
  std::vector<float> out(static_cast<std::size_t>(kB * kD));
  for (int i = 0; i < kB; ++i) {
    int at = 0;
    for (int j = 1; j < kD; ++j)
      if (std::abs(p.at<double>(i, j)) > std::abs(p.at<double>(i, at))) at = j;
    const double sign = p.at<double>(i, at) < 0 ? -1.0 : 1.0;
    for (int j = 0; j < kD; ++j)
      out[static_cast<std::size_t>(i * kD + j)] = static_cast<float>(sign * p.at<double>(i, j));
  }
  return out;
}

struct Model {
  std::string variant;
  std::vector<float> projection, threshold;
  std::uint64_t hash = 0;
  double train_fpr95 = 0;
  int subspace = kD;                // directions used (kD = the paper's projection)
  bool median = false;              // thresholds at the median instead of the paper's rule
  std::vector<std::string> trials;  // "k/rule: training FPR95" of every candidate
};

// Candidates: (directions, median thresholds); the first is the paper's LDAHash.
constexpr std::pair<int, bool> kCandidates[] = {{kD, false}, {64, false}, {64, true}, {48, false},
                                                {48, true},  {32, false}, {32, true}};

// SIFT vectors of every view's keypoints (the descriptor's own cv::SIFT), views in parallel.
std::vector<cv::Mat> sift_vectors(const vpr::cli::Tool& tool, const vf::PatchPairs& data, unsigned threads) {
  std::vector<cv::Mat> sift(data.views.size());
  vpr::cli::ProgressBar progress = tool.progress("SIFT", "views");
  const std::function<cv::Mat(std::size_t)> describe = [&](std::size_t v) {
    std::vector<cv::KeyPoint> k = data.views[v].keypoints;
    cv::Mat out;
    if (!k.empty()) vf::ldahash_sift()->compute(data.views[v].image, k, out);
    if (k.size() != data.views[v].keypoints.size() || out.rows != static_cast<int>(k.size()))
      throw vpr::Error("SIFT dropped keypoints");
    return out;
  };
  vpr::parallel_ordered<cv::Mat>(data.views.size(), threads, 0, describe, [&](std::size_t v, cv::Mat&& m) {
    sift[v] = std::move(m);
    progress.update(v + 1, data.views.size());
  });
  progress.finish();
  return sift;
}

// FPR at 95% recall of a model's bits on patch pairs.
double model_fpr95(const Model& m, const vf::PatchPairs& data, const std::vector<cv::Mat>& sift) {
  static vf::LdaHashModel lm{};
  std::copy(m.projection.begin(), m.projection.end(), lm.projection);
  std::copy(m.threshold.begin(), m.threshold.end(), lm.threshold);
  std::vector<double> dm, dn;
  std::uint8_t ba[16], bb[16];
  for (const auto& p : data.pairs) {
    vf::ldahash_bits(lm, sift[p.view_a].ptr<float>(static_cast<int>(p.key_a)), ba);
    vf::ldahash_bits(lm, sift[p.view_b].ptr<float>(static_cast<int>(p.key_b)), bb);
    int d = 0;
    for (int k = 0; k < 16; ++k) d += std::popcount(static_cast<unsigned>(ba[k] ^ bb[k]));
    (p.match ? dm : dn).push_back(d);
  }
  return vf::fpr_at_recall(dm, dn);
}

std::string describe(const Model& m) {
  if (m.subspace == kD) return "paper (all 128 directions, FN+FP thresholds)";
  return "top " + std::to_string(m.subspace) + " mixed, " + (m.median ? "median" : "FN+FP") + " thresholds";
}

void learn(const vpr::cli::Tool& tool, const Options& opt) {
  const std::uint64_t seed = tool.common().seed;
  const unsigned threads = tool.threads();
  const std::vector<vpr::learn::PairFiles> pairs = vpr::learn::pair_files(opt.pair_words);
  if (opt.images.empty() && pairs.empty()) throw vpr::UsageError("no training images given");
  if (!(opt.alpha > 0) || !(opt.regularization >= 0))
    throw vpr::UsageError("--alpha must be positive, --regularization >= 0");

  vf::ExtractorOptions eo;
  eo.descriptor = "ldahash";
  eo.max_features = static_cast<std::uint32_t>(opt.max_keypoints);
  const vf::Extractor extractor(eo);
  const vf::KeypointFn detect = [&](const cv::Mat& gray) { return extractor.keypoints(gray); };

  // 1: patch pairs.
  const vf::PatchPairs data =
      vpr::learn::training_pairs(tool, opt.images, pairs, opt.views, vf::ldahash_sampling(), extractor);
  const std::size_t matches = data.matches();
  const std::size_t non_matches = data.pairs.size() - matches;
  if (matches < 1000 || non_matches < 1000)
    throw vpr::Error("too few training pairs (" + std::to_string(matches) + " matches)");
  std::cerr << data.pairs.size() << " pairs (" << matches << " matches) from " << data.views.size() << " views\n";

  // 2: SIFT vectors of every view's keypoints.
  const std::vector<cv::Mat> sift = sift_vectors(tool, data, threads);
  // Diagnostic: patch pairs of --evaluate images (2 views each, the tests' seed 2026), whose FPR95
  // is printed for every candidate; nothing of them enters the model or the output.
  vf::PatchPairs eval_data;
  std::vector<cv::Mat> eval_sift;
  if (!opt.evaluate.empty()) {
    std::vector<cv::Mat> eval_images;
    for (const std::string& path : opt.evaluate) eval_images.push_back(vf::load_gray(path));
    eval_data =
        vf::make_patch_pairs(eval_images, 2, vf::ldahash_sampling(), {}, detect, vf::PairOptions{}, 2026, threads);
    eval_sift = sift_vectors(tool, eval_data, threads);
  }
  auto vec = [&](std::uint32_t view, std::uint32_t key) { return sift[view].ptr<float>(static_cast<int>(key)); };

  // 3: covariances of the differences.
  cv::Mat sp = cv::Mat::zeros(kD, kD, CV_64F), sn = cv::Mat::zeros(kD, kD, CV_64F);
  std::vector<double> diff(kD);
  for (const auto& p : data.pairs) {
    const float* a = vec(p.view_a, p.key_a);
    const float* b = vec(p.view_b, p.key_b);
    for (int j = 0; j < kD; ++j)
      diff[static_cast<std::size_t>(j)] = static_cast<double>(a[j]) - static_cast<double>(b[j]);
    cv::Mat& s = p.match ? sp : sn;
    for (int r = 0; r < kD; ++r) {
      double* row = s.ptr<double>(r);
      const double dr = diff[static_cast<std::size_t>(r)];
      for (int c = 0; c < kD; ++c) row[c] += dr * diff[static_cast<std::size_t>(c)];
    }
  }
  sp /= static_cast<double>(matches);
  sn /= static_cast<double>(non_matches);
  const double ridge = opt.regularization * cv::trace(sp)[0] / kD;
  for (int i = 0; i < kD; ++i) sp.at<double>(i, i) += ridge;

  // 3b: each variant's basis: 128 directions, the most discriminative first.
  cv::Mat lda_basis, dif_basis;
  {
    const cv::Mat w = inverse_sqrt(sp);
    cv::Mat values, vectors;
    cv::eigen(w * sn * w, values, vectors);
    lda_basis = vectors * w;
  }
  {
    cv::Mat values;
    cv::eigen(sn - opt.alpha * sp, values, dif_basis);
  }
  // The seeded Gaussian mixing matrix G (128 x 128; Box-Muller on uniform01).
  cv::Mat mixing(kB, kD, CV_64F);
  {
    std::mt19937_64 g(seed ^ 0x4c44414861736855ULL);
    for (int i = 0; i < kB; ++i)
      for (int j = 0; j < kD; ++j) {
        const double u1 = 1.0 - vf::uniform01(g), u2 = vf::uniform01(g);
        mixing.at<double>(i, j) = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
      }
  }

  // 4: thresholds of a projection; then the training FPR95 with the model's own bits.
  const std::size_t n_pairs = data.pairs.size();
  std::vector<double> projected(static_cast<std::size_t>(kB) * 2 * n_pairs);  // [bit][2 * pair + side]
  auto fit = [&](Model& m) {
    m.threshold.assign(kB, 0.0f);
    // Every pair's two vectors projected on every row: s = sum_j row[j] * x[j] in double, j = 0, 1, ...
    // in that order for each bit, so the sums are the same to the last bit as one dot product at a
    // time; the 128 bits' independent sums sit side by side (the inner loop over bits vectorises),
    // which hides the latency of the sequential additions. Blocks of pairs in parallel.
    std::vector<double> columns(static_cast<std::size_t>(kD) * kB);  // [j][bit]
    for (int bit = 0; bit < kB; ++bit)
      for (int j = 0; j < kD; ++j)
        columns[static_cast<std::size_t>(j * kB + bit)] =
            static_cast<double>(m.projection[static_cast<std::size_t>(bit * kD + j)]);
    constexpr std::size_t kBlock = 256;
    vpr::parallel_for((n_pairs + kBlock - 1) / kBlock, threads, [&](std::size_t block, unsigned) {
      alignas(64) double sum[kB];
      for (std::size_t i = block * kBlock; i < std::min(n_pairs, (block + 1) * kBlock); ++i)
        for (std::size_t side = 0; side < 2; ++side) {
          const auto& p = data.pairs[i];
          const float* x = side == 0 ? vec(p.view_a, p.key_a) : vec(p.view_b, p.key_b);
          std::fill(std::begin(sum), std::end(sum), 0.0);
          for (int j = 0; j < kD; ++j) {
            const double xj = static_cast<double>(x[j]);
            const double* c = columns.data() + static_cast<std::size_t>(j) * kB;
            for (int bit = 0; bit < kB; ++bit) sum[bit] += c[bit] * xj;
          }
          for (int bit = 0; bit < kB; ++bit)
            projected[static_cast<std::size_t>(bit) * 2 * n_pairs + 2 * i + side] = sum[bit];
        }
    });
    vpr::parallel_for(kB, threads, [&](std::size_t bit, unsigned) {
      const double* row = projected.data() + bit * 2 * n_pairs;
      std::vector<double> mlo, mhi, nlo, nhi, pooled;
      for (std::size_t i = 0; i < n_pairs; ++i) {
        const auto& p = data.pairs[i];
        const double a = row[2 * i], b = row[2 * i + 1];
        (p.match ? mlo : nlo).push_back(std::min(a, b));
        (p.match ? mhi : nhi).push_back(std::max(a, b));
        pooled.push_back(a);
        pooled.push_back(b);
      }
      for (auto* v : {&mlo, &mhi, &nlo, &nhi, &pooled}) std::sort(v->begin(), v->end());
      // The threshold is stored as a float: choose among float candidates so that it is exact.
      auto candidate = [&](std::size_t k) {
        return static_cast<double>(static_cast<float>(pooled[pooled.size() * k / 1024]));
      };
      double best_t = candidate(512);  // the median
      if (!m.median) {
        // A pair's bit differs at threshold t iff lo <= t < hi: #(lo <= t) - #(hi <= t).
        auto split = [](const std::vector<double>& l, const std::vector<double>& h, double t) {
          return static_cast<double>(std::upper_bound(l.begin(), l.end(), t) - l.begin()) -
                 static_cast<double>(std::upper_bound(h.begin(), h.end(), t) - h.begin());
        };
        double best_cost = 1e300;
        for (std::size_t k = 1; k < 1024; ++k) {
          const double t = candidate(k);
          const double cost = split(mlo, mhi, t) / static_cast<double>(matches) + 1.0 -
                              split(nlo, nhi, t) / static_cast<double>(non_matches);
          if (cost < best_cost) {
            best_cost = cost;
            best_t = t;
          }
        }
      }
      m.threshold[bit] = static_cast<float>(best_t);
    });
    m.hash = vf::ldahash_hash(m.projection.data(), m.threshold.data());
    m.train_fpr95 = model_fpr95(m, data, sift);
  };

  // 4b: per variant, the paper's projection (all 128 directions) and the top k directions mixed by
  // G's first k columns, for k in kSubspaces; the lowest training FPR95 is kept (ties: the earlier).
  std::vector<Model> models;
  for (const auto& [variant, basis] : {std::pair<std::string, cv::Mat>{"lda", lda_basis}, {"dif", dif_basis}}) {
    Model best;
    std::vector<std::string> trials;
    for (const auto& [k, median] : kCandidates) {
      Model m;
      m.variant = variant;
      m.subspace = k;
      m.median = median;
      m.projection = k == kD ? rows_of(basis) : rows_of(mixing.colRange(0, k) * basis.rowRange(0, k));
      fit(m);
      trials.push_back(describe(m) + ": " + fixed(m.train_fpr95, 4));
      std::cerr << "ldahash-" << variant << "-128, " << trials.back();
      if (!eval_data.pairs.empty())
        std::cerr << " (evaluation images: " << fixed(model_fpr95(m, eval_data, eval_sift), 4) << ")";
      std::cerr << "\n";
      if (best.projection.empty() || m.train_fpr95 < best.train_fpr95) best = m;
    }
    best.trials = trials;
    std::cerr << "ldahash-" << variant << "-128: kept " << describe(best) << ", training FPR95 "
              << fixed(best.train_fpr95, 4) << ", fnv1a64 " << vf::hash_hex(best.hash) << "\n";
    models.push_back(best);
  }
  // SIFT itself (L2), for reference.
  std::vector<double> dm, dn;
  for (const auto& p : data.pairs) {
    const double d = cv::norm(cv::Mat(1, kD, CV_32F, const_cast<float*>(vec(p.view_a, p.key_a))),
                              cv::Mat(1, kD, CV_32F, const_cast<float*>(vec(p.view_b, p.key_b))), cv::NORM_L2);
    (p.match ? dm : dn).push_back(d);
  }
  const double sift_fpr95 = vf::fpr_at_recall(dm, dn);
  std::cerr << "SIFT (L2): training FPR95 " << fixed(sift_fpr95, 4) << "\n";

  // 5: write.
  std::ostringstream out;
  const std::string& program = tool.name();
  out << "// LDAHash-128 models (Strecha et al., PAMI 2012), LEARNED. GENERATED - do not edit; remake them\n"
      << "// with the command below (see lib/vpr/features/models/README.md).\n"
      << "// Made by " << program << " (tools/learn/learn_ldahash.cpp):\n"
      << "//   " << program << " -o " << opt.output << " --seed " << seed << " --views " << opt.views
      << " --max-keypoints " << opt.max_keypoints << " --alpha " << fixed(opt.alpha, 3) << " --regularization "
      << fixed(opt.regularization, 6);
  vpr::learn::write_training_data(out, pairs, opt.images);
  out << "// Pairs: " << data.pairs.size() << " (" << matches << " matches, " << non_matches << " non-matches) from "
      << data.views.size() << " views.\n"
      << "// Training FPR at 95% recall: SIFT L2 " << fixed(sift_fpr95, 4);
  for (const Model& m : models) out << ", ldahash-" << m.variant << "-128 " << fixed(m.train_fpr95, 4);
  out << ".\n";
  for (const Model& m : models) {
    out << "// " << m.variant << " candidates (training FPR95):";
    for (const std::string& t : m.trials) out << " " << t << ";";
    out << " kept " << describe(m) << ".\n";
  }
  out << "// One model per entry: {variant, FNV-1a 64 of the data, {P row by row}, {t}}.\n";
  for (const Model& m : models) {
    out << "{\"" << m.variant << "\", 0x" << vf::hash_hex(m.hash) << "ULL,\n {";
    for (std::size_t i = 0; i < m.projection.size(); ++i) {
      out << hex_float(m.projection[i]) << (i + 1 < m.projection.size() ? "," : "");
      out << ((i + 1) % 8 == 0 ? "\n  " : " ");
    }
    out << "},\n {";
    for (std::size_t i = 0; i < m.threshold.size(); ++i) {
      out << hex_float(m.threshold[i]) << (i + 1 < m.threshold.size() ? "," : "");
      out << ((i + 1) % 8 == 0 ? "\n  " : " ");
    }
    out << "}},\n";
  }

  vpr::learn::write_table(opt.output, out.str());
}

}  // namespace

int main(int argc, char** argv) {
  vpr::cli::Tool tool(
      "vpr-learn-ldahash",
      "Learns the LDAHash-128 models (LDA and DIF) and writes them as a C++ table (lib/vpr/features/models/README.md)");
  Options o;
  CLI::App& app = tool.app();
  vpr::learn::add_learner_options(tool, o, 1, 2);
  vpr::learn::add_bounded(app, "--views", o.views, "random views of every image", 1, 10000000);
  vpr::learn::add_bounded(app, "--max-keypoints", o.max_keypoints,
                          "keypoints per image (vpr-extract's, strongest first)", 1, 10000000);
  app.add_option("--alpha", o.alpha, "DIF: B = eigenvectors of Sigma_N - alpha Sigma_P")->capture_default_str();
  app.add_option("--regularization", o.regularization, "added to Sigma_P's diagonal, times trace / 128")
      ->capture_default_str();
  app.add_option("--evaluate", o.evaluate,
                 "diagnostic: also print each candidate's FPR95 on these images (repeatable)");
  vpr::learn::add_pair_option(app, o.pair_words);
  return tool.run(argc, argv, [&] { learn(tool, o); });
}

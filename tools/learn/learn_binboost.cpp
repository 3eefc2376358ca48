// vpr-learn-binboost: learns the BinBoost-064 model (Trzcinski, Christoudias, Fua, Lepetit, CVPR 2013)
// and writes it as the C++ table binboost_064.inc that lib/vpr/features/binboost.cpp compiles in.
// How the committed table was made, and what each setting was measured to do, is in
// lib/vpr/features/models/README.md and docs/descriptors.md; `--help` lists the options.
//
// 1. Patch pairs (vpr/features/patch_pairs.hpp): every IMAGE against --views seeded random
//    transformations of itself (binboost_sampling()), plus every real --pair with its homography;
//    keypoints and their order are exactly vpr-extract's (`-d binboost`); one random non-match per
//    match; at most --max-pairs matches and as many non-matches (a seeded subset, in order).
// 2. A seeded pool of --pool weak-learner features (rectangle R, orientation e; binboost.hpp), phi of
//    every feature on every patch, pre-sorted so that a feature's best threshold under any weights is
//    one sweep.
// 3. Boosting, bit by bit, with pair weights W and labels l = +1 (match) / -1 (non-match):
//    a. the first weak learner maximises J = sum W l h(x) h(y) over --candidates drawn features;
//    b. up to --learners in all, by gradient boosting of the relaxed objective sum W l F(x) F(y), each
//       with the weight (+-2^-k) and bias that give the bit the largest J, kept only if J grows;
//    c. W *= exp(-gamma l c_k), c_k = +1 if the pair's bits agree, else -1, gamma = --shrinkage x
//       atanh(J_k), normalised.
// 4. The descriptor's own code (binboost_bits) recomputes every training patch's bits from the model
//    to be written; they must equal the learned bits.
// 5. Written as float hexadecimal literals (exact) with the model's FNV-1a hash and a header with the
//    command, the data and each bit's J. Output bytes do not depend on -t.
#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "learner.hpp"
#include "vpr/cli/tool.hpp"
#include "vpr/core/error.hpp"
#include "vpr/core/parallel.hpp"
#include "vpr/features/binboost.hpp"
#include "vpr/features/extractor.hpp"
#include "vpr/features/image.hpp"
#include "vpr/features/ldahash.hpp"
#include "vpr/features/patch_pairs.hpp"
#include "vpr/features/warp.hpp"
#include "vpr/io/byte_io.hpp"

namespace {

namespace vf = vpr::features;
constexpr int kBits = vf::kBinBoostBits;

struct Options : vpr::learn::CommonLearnerOptions {
  int views = 3;
  int max_keypoints = 600;
  int max_pairs = 12000;
  int learners = 32;
  int pool = 1000;
  int candidates = 200;
  double shrinkage = 0.1;
  std::vector<std::string> pair_words;  // --pair, four words each
};

using vpr::learn::fixed;
using vpr::learn::hex_float;

// An integer uniform in [0, n) from one draw (the same on every platform).
std::size_t below(std::mt19937_64& rng, std::size_t n) {
  return std::min(n - 1, static_cast<std::size_t>(vf::uniform01(rng) * static_cast<double>(n)));
}

struct Feature {
  std::uint8_t x0, y0, x1, y1, orientation;
};

std::vector<Feature> make_pool(int n, std::mt19937_64& rng) {
  constexpr std::size_t kSide = vf::kBinBoostPatch;
  std::vector<Feature> pool;
  for (int i = 0; i < n; ++i) {
    const std::size_t w = 2 + below(rng, kSide - 1), h = 2 + below(rng, kSide - 1);
    const std::size_t x0 = below(rng, kSide - w + 1), y0 = below(rng, kSide - h + 1);
    const std::size_t e = below(rng, 2 * vf::kBinBoostOrientations);  // 8..15: normalised by the patch
    pool.push_back({static_cast<std::uint8_t>(x0), static_cast<std::uint8_t>(y0), static_cast<std::uint8_t>(x0 + w),
                    static_cast<std::uint8_t>(y0 + h), static_cast<std::uint8_t>(e)});
  }
  return pool;
}

// Indices [0, n) in increasing order: all of them, or a seeded subset of `keep`.
std::vector<std::size_t> subset(std::size_t n, std::size_t keep, std::mt19937_64& rng) {
  std::vector<std::size_t> all(n);
  for (std::size_t i = 0; i < n; ++i) all[i] = i;
  if (keep >= n) return all;
  for (std::size_t i = 0; i < keep; ++i) std::swap(all[i], all[i + below(rng, n - i)]);  // partial Fisher-Yates
  all.resize(keep);
  std::sort(all.begin(), all.end());
  return all;
}

// The training pairs as indices into the unique patches.
struct Training {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> keys;  // (view, key) of every unique patch
  std::vector<std::uint32_t> a, b;                            // patches of pair i
  std::vector<double> label;                                  // +1 match, -1 non-match
};

Training select_pairs(const vf::PatchPairs& data, std::size_t max_pairs, std::mt19937_64& rng) {
  std::vector<std::size_t> matches, non;
  for (std::size_t i = 0; i < data.pairs.size(); ++i) (data.pairs[i].match ? matches : non).push_back(i);
  std::vector<std::size_t> chosen;
  for (const auto* list : {&matches, &non})
    for (std::size_t j : subset(list->size(), max_pairs, rng)) chosen.push_back((*list)[j]);
  std::sort(chosen.begin(), chosen.end());
  Training t;
  std::unordered_map<std::uint64_t, std::uint32_t> index;
  auto patch = [&](std::uint32_t view, std::uint32_t key) {
    const std::uint64_t id = (static_cast<std::uint64_t>(view) << 32) | key;
    const auto [it, added] = index.emplace(id, static_cast<std::uint32_t>(t.keys.size()));
    if (added) t.keys.emplace_back(view, key);
    return it->second;
  };
  for (std::size_t i : chosen) {
    const auto& p = data.pairs[i];
    t.a.push_back(patch(p.view_a, p.key_a));
    t.b.push_back(patch(p.view_b, p.key_b));
    t.label.push_back(p.match ? 1.0 : -1.0);
  }
  return t;
}

// The patch of a view's keypoint (which the extractor has already checked to fit), given the view's
// smooth_exact image.
vf::BinBoostPatch patch_of(const vf::PatchPairs::View& view, const cv::Mat& smoothed, std::uint32_t key) {
  int cx = 0, cy = 0;
  if (!vf::keypoint_pixel(view.keypoints[key].pt, view.image.size(), vf::kBinBoostBorder, vf::kBinBoostBorder - 1, cx,
                          cy))
    throw vpr::Error("a training keypoint has no whole patch");
  vf::BinBoostPatch p;
  p.compute(smoothed, cx, cy);
  return p;
}

// Calls body(patch index, patch) for every unique training patch, views in parallel (each view
// smoothed once).
void for_each_patch(const vf::PatchPairs& data, const std::vector<std::pair<std::uint32_t, std::uint32_t>>& keys,
                    unsigned threads, const std::function<void(std::size_t, const vf::BinBoostPatch&)>& body,
                    vpr::cli::ProgressBar* progress = nullptr) {
  std::vector<std::vector<std::size_t>> by_view(data.views.size());
  for (std::size_t p = 0; p < keys.size(); ++p) by_view[keys[p].first].push_back(p);
  std::atomic<std::size_t> done{0};
  vpr::parallel_for(by_view.size(), threads, [&](std::size_t v, unsigned worker) {
    if (by_view[v].empty()) return;
    const cv::Mat smoothed = vf::smooth_exact(data.views[v].image);
    for (std::size_t p : by_view[v]) body(p, patch_of(data.views[v], smoothed, keys[p].second));
    const std::size_t now = done += by_view[v].size();
    if (progress != nullptr && worker == 0) progress->update(now, keys.size());
  });
}

double atanh_clamped(double j) { return std::atanh(std::clamp(j, -1.0 + 1e-12, 1.0 - 1e-12)); }

void normalise(std::vector<double>& w) {
  double s = 0;
  for (double v : w) s += v;
  for (double& v : w) v /= s;
}

struct BitReport {
  double j;      // weighted correlation of the bit under W
  int learners;  // weak learners with a weight
};

void learn(const vpr::cli::Tool& tool, const Options& opt) {
  const std::uint64_t seed = tool.common().seed;
  const unsigned threads = tool.threads();
  const std::vector<vpr::learn::PairFiles> pairs = vpr::learn::pair_files(opt.pair_words);
  if (opt.images.empty() && pairs.empty()) throw vpr::UsageError("no training images given");
  if (!(opt.shrinkage > 0 && opt.shrinkage <= 1)) throw vpr::UsageError("--shrinkage must be in (0, 1]");
  const auto d = static_cast<std::size_t>(opt.learners);

  vf::ExtractorOptions eo;
  eo.descriptor = "binboost";
  eo.max_features = static_cast<std::uint32_t>(opt.max_keypoints);
  const vf::Extractor extractor(eo);

  // 1: patch pairs.
  const vf::PatchPairs data =
      vpr::learn::training_pairs(tool, opt.images, pairs, opt.views, vf::binboost_sampling(), extractor);
  std::mt19937_64 rng(seed ^ 0x42696e426f6f7374ULL);
  const Training t = select_pairs(data, static_cast<std::size_t>(opt.max_pairs), rng);
  const std::size_t n = t.label.size();
  const auto matches = static_cast<std::size_t>(std::count(t.label.begin(), t.label.end(), 1.0));
  if (matches < 1000 || n - matches < 1000)
    throw vpr::Error("too few training pairs (" + std::to_string(matches) + " matches)");
  const std::size_t np = t.keys.size();
  std::cerr << data.pairs.size() << " pairs (" << data.matches() << " matches) from " << data.views.size()
            << " views; training on " << n << " (" << matches << " matches), " << np << " patches\n";

  // 2: the feature pool, phi[f * np + p], and per feature both ends of every pair sorted by phi:
  // code = (pair << 2) | (the larger end << 1) | (last of its equal values).
  const std::vector<Feature> pool = make_pool(opt.pool, rng);
  const std::size_t nf = pool.size();
  std::vector<float> phi(nf * np);
  {
    vpr::cli::ProgressBar progress = tool.progress("features", "patches");
    for_each_patch(
        data, t.keys, threads,
        [&](std::size_t p, const vf::BinBoostPatch& patch) {
          for (std::size_t f = 0; f < nf; ++f) {
            const Feature& q = pool[f];
            phi[f * np + p] = patch.phi(q.x0, q.y0, q.x1, q.y1, q.orientation);
          }
        },
        &progress);
    progress.finish();
  }
  std::vector<std::uint32_t> events(nf * 2 * n);
  vpr::parallel_for(nf, threads, [&](std::size_t f, unsigned) {
    const float* v = phi.data() + f * np;
    std::vector<std::pair<float, std::uint32_t>> e(2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const float pa = v[t.a[i]], pb = v[t.b[i]];
      e[2 * i] = {std::min(pa, pb), static_cast<std::uint32_t>(i << 2)};
      e[2 * i + 1] = {std::max(pa, pb), static_cast<std::uint32_t>((i << 2) | 2U)};
    }
    std::sort(e.begin(), e.end());
    std::uint32_t* out = events.data() + f * 2 * n;
    for (std::size_t k = 0; k < e.size(); ++k)
      out[k] = e[k].second | (k + 1 == e.size() || e[k + 1].first != e[k].first ? 1U : 0U);
  });
  // Per feature, the patches sorted by phi: code = (patch << 1) | (last of its equal values).
  std::vector<std::uint32_t> order(nf * np);
  vpr::parallel_for(nf, threads, [&](std::size_t f, unsigned) {
    const float* v = phi.data() + f * np;
    std::vector<std::pair<float, std::uint32_t>> e(np);
    for (std::size_t p = 0; p < np; ++p) e[p] = {v[p], static_cast<std::uint32_t>(p)};
    std::sort(e.begin(), e.end());
    std::uint32_t* out = order.data() + f * np;
    for (std::size_t k = 0; k < np; ++k)
      out[k] = (e[k].second << 1) | (k + 1 == np || e[k + 1].first != e[k].first ? 1U : 0U);
  });
  auto value_of = [&](std::size_t f, std::uint32_t p) { return phi[f * np + p]; };

  // The best threshold of `drawn` features under a criterion that one sweep of `codes` evaluates:
  // `step(code)` is the change of the criterion when T passes that code's value (a functor, not a
  // std::function: the sweep is most of the training time, and the call must inline). Returns the index
  // in `drawn`, the code at T, and the criterion (ties: the earlier draw, then the smaller T).
  struct Best {
    double value = -1e300;
    std::size_t code_at = 0;
  };
  auto best_threshold = [&](const std::vector<std::size_t>& drawn, const std::vector<std::uint32_t>& codes,
                            std::size_t per, double start, const auto& step, bool both_signs) {
    std::vector<Best> best(drawn.size());
    vpr::parallel_for(drawn.size(), threads, [&](std::size_t c, unsigned) {
      const std::uint32_t* e = codes.data() + drawn[c] * per;
      double s = start;
      Best b;
      for (std::size_t k = 0; k + 1 < per; ++k) {  // not the last value: T above everything says nothing
        s += step(e[k]);
        if ((e[k] & 1U) == 0) continue;
        const double v = both_signs ? std::abs(s) : s;
        if (v > b.value) b = {v, k};
      }
      best[c] = b;
    });
    std::size_t pick = 0;
    for (std::size_t c = 1; c < drawn.size(); ++c)
      if (best[c].value > best[pick].value) pick = c;
    return std::pair<std::size_t, Best>{pick, best[pick]};
  };

  // 3: boosting.
  std::vector<double> W(n, 1.0 / static_cast<double>(n));
  std::vector<vf::BinBoostWeak> model;
  std::vector<float> bias;
  std::vector<BitReport> report;
  std::vector<int> hamming(n, 0);
  std::vector<double> wl(n);
  vpr::cli::ProgressBar progress = tool.progress("boosting", "bits");
  for (int bit = 0; bit < kBits; ++bit) {
    for (std::size_t i = 0; i < n; ++i) wl[i] = W[i] * t.label[i];
    double total = 0;
    for (double v : wl) total += v;
    auto draw = [&] {
      std::vector<std::size_t> drawn(static_cast<std::size_t>(opt.candidates));
      for (std::size_t& f : drawn) f = below(rng, nf);
      return drawn;
    };
    std::vector<double> F(np, 0.0);  // the bit's sum per patch, as binboost_bits adds it
    std::vector<vf::BinBoostWeak> learners;
    // The bit's J under W for sums F with the best bias (one sweep over both ends of every pair: a
    // pair's bits differ exactly when min F <= bias < max F), and that bias as a float.
    auto with_bias = [&](const std::vector<double>& sums, float& bias_out) {
      std::vector<std::pair<double, std::uint32_t>> e(2 * n);
      for (std::size_t i = 0; i < n; ++i) {
        const double fa = sums[t.a[i]], fb = sums[t.b[i]];
        e[2 * i] = {std::min(fa, fb), static_cast<std::uint32_t>(i << 1)};
        e[2 * i + 1] = {std::max(fa, fb), static_cast<std::uint32_t>((i << 1) | 1U)};
      }
      std::sort(e.begin(), e.end());
      double s = 0, best = -2;
      bias_out = 0;
      for (std::size_t k = 0; k + 1 < e.size(); ++k) {
        const double v = wl[e[k].second >> 1];
        s += (e[k].second & 1U) != 0 ? -v : v;
        if (e[k + 1].first != e[k].first && total - 2 * s > best) {
          // bit = sum > bias: this value, as the smallest float not below it.
          float f = static_cast<float>(e[k].first);
          if (static_cast<double>(f) < e[k].first) f = std::nextafter(f, std::numeric_limits<float>::infinity());
          best = total - 2 * s;
          bias_out = f;
        }
      }
      // J with the float bias (the bits the descriptor computes).
      double j = 0;
      for (std::size_t i = 0; i < n; ++i)
        j +=
            wl[i] *
            ((sums[t.a[i]] > static_cast<double>(bias_out)) == (sums[t.b[i]] > static_cast<double>(bias_out)) ? 1 : -1);
      return j;
    };

    // a. The first learner: the largest J = sum W l h(x) h(y) (a pair's two patches fall on
    //    different sides of T exactly when min phi <= T < max phi).
    {
      const std::vector<std::size_t> drawn = draw();
      const auto [pick, b] = best_threshold(
          drawn, events, 2 * n, total,
          [&](std::uint32_t code) {
            const double v = 2 * wl[code >> 2];
            return (code & 2U) != 0 ? v : -v;
          },
          false);
      const std::size_t f = drawn[pick];
      const std::uint32_t code = events[f * 2 * n + b.code_at];
      const std::size_t i = code >> 2;
      const float threshold = (code & 2U) != 0 ? std::max(value_of(f, t.a[i]), value_of(f, t.b[i]))
                                               : std::min(value_of(f, t.a[i]), value_of(f, t.b[i]));
      const Feature& q = pool[f];
      learners.push_back({q.x0, q.y0, q.x1, q.y1, q.orientation, threshold, 1.0f});
      for (std::size_t p = 0; p < np; ++p) F[p] = value_of(f, static_cast<std::uint32_t>(p)) <= threshold ? 1.0 : -1.0;
    }
    float bit_bias = 0;
    double j_bit = with_bias(F, bit_bias);
    // b. More learners by gradient boosting of the relaxed objective sum W l F(x) F(y): the next
    //    learner maximises |sum_p h(p) u_p|, u_p = sum over p's pairs of W l F(partner), with the
    //    weight (signed, 1/2^k, k = 0..3) and bias that give the best J; kept only if J grows.
    std::vector<double> u(np);
    for (std::size_t step = 1; step < d; ++step) {
      std::fill(u.begin(), u.end(), 0.0);
      for (std::size_t i = 0; i < n; ++i) {
        u[t.a[i]] += wl[i] * F[t.b[i]];
        u[t.b[i]] += wl[i] * F[t.a[i]];
      }
      double utotal = 0;
      for (double v : u) utotal += v;
      const std::vector<std::size_t> drawn = draw();
      // h = +1 where phi <= T: sum_p h u_p = -utotal + 2 sum_{phi_p <= T} u_p.
      const auto [pick, b] = best_threshold(
          drawn, order, np, -utotal, [&](std::uint32_t code) { return 2 * u[code >> 1]; }, true);
      const std::size_t f = drawn[pick];
      const float threshold = value_of(f, order[f * np + b.code_at] >> 1);
      // The sign of the criterion at T.
      double g = -utotal;
      for (std::size_t p = 0; p < np; ++p)
        if (value_of(f, static_cast<std::uint32_t>(p)) <= threshold) g += 2 * u[p];
      double best_j = j_bit;
      float best_w = 0, best_bias = bit_bias;
      std::vector<double> trial(np);
      for (int k = 0; k < 4; ++k) {
        const float w = static_cast<float>((g < 0 ? -1.0 : 1.0) / static_cast<double>(1 << k));
        for (std::size_t p = 0; p < np; ++p)
          trial[p] = F[p] + (value_of(f, static_cast<std::uint32_t>(p)) <= threshold ? static_cast<double>(w)
                                                                                     : -static_cast<double>(w));
        float tb = 0;
        const double j = with_bias(trial, tb);
        if (j > best_j) {
          best_j = j;
          best_w = w;
          best_bias = tb;
        }
      }
      if (best_w == 0.0f) continue;  // no weight helps this bit: try other draws
      const Feature& q = pool[f];
      learners.push_back({q.x0, q.y0, q.x1, q.y1, q.orientation, threshold, best_w});
      for (std::size_t p = 0; p < np; ++p)
        F[p] += value_of(f, static_cast<std::uint32_t>(p)) <= threshold ? static_cast<double>(best_w)
                                                                        : -static_cast<double>(best_w);
      j_bit = best_j;
      bit_bias = best_bias;
    }
    const std::size_t used = learners.size();
    learners.resize(d, vf::BinBoostWeak{0, 0, 1, 1, 0, 0.0f, 0.0f});  // unused slots: weight 0 adds nothing
    bias.push_back(bit_bias);
    report.push_back({j_bit, static_cast<int>(used)});
    // c. The next bit is learned where this one and the earlier ones fail.
    const double gamma = opt.shrinkage * atanh_clamped(j_bit);
    for (std::size_t i = 0; i < n; ++i) {
      const bool same = (F[t.a[i]] > static_cast<double>(bit_bias)) == (F[t.b[i]] > static_cast<double>(bit_bias));
      hamming[i] += same ? 0 : 1;
      W[i] *= std::exp(-gamma * t.label[i] * (same ? 1 : -1));
    }
    normalise(W);
    model.insert(model.end(), learners.begin(), learners.end());
    progress.update(static_cast<std::uint64_t>(bit + 1), kBits);
  }
  progress.finish();

  // 4: the extractor's own bits of every training patch under the learned model.
  const vf::BinBoostModel learned{vf::binboost_hash(model, bias), opt.learners, model, bias};
  std::vector<std::uint64_t> codes(np);
  for_each_patch(data, t.keys, threads, [&](std::size_t p, const vf::BinBoostPatch& patch) {
    std::uint8_t bytes[kBits / 8];
    vf::binboost_bits(learned, patch, bytes);
    std::uint64_t c = 0;
    for (int k = 0; k < kBits / 8; ++k) c |= static_cast<std::uint64_t>(bytes[k]) << (8 * k);
    codes[p] = c;
  });
  std::vector<double> dm, dn;
  for (std::size_t i = 0; i < n; ++i) {
    const int dist = std::popcount(codes[t.a[i]] ^ codes[t.b[i]]);
    if (dist != hamming[i]) throw vpr::Error("internal: the extractor's bits differ from the learned bits");
    (t.label[i] > 0 ? dm : dn).push_back(dist);
  }
  const double train_fpr95 = vf::fpr_at_recall(dm, dn);
  std::cerr << "binboost-064: training FPR95 " << fixed(train_fpr95, 4) << ", fnv1a64 " << vf::hash_hex(learned.hash)
            << "\n";

  // 5: write.
  std::ostringstream out;
  const std::string& program = tool.name();
  out << "// BinBoost-064 model (Trzcinski et al., CVPR 2013), LEARNED. GENERATED - do not edit; remake it\n"
      << "// with the command below (see lib/vpr/features/models/README.md).\n"
      << "// Made by " << program << " (tools/learn/learn_binboost.cpp):\n"
      << "//   " << program << " -o " << opt.output << " --seed " << seed << " --views " << opt.views
      << " --max-keypoints " << opt.max_keypoints << " --max-pairs " << opt.max_pairs << " --learners " << opt.learners
      << " --pool " << opt.pool << " --candidates " << opt.candidates << " --shrinkage " << fixed(opt.shrinkage, 3);
  vpr::learn::write_training_data(out, pairs, opt.images);
  out << "// Pairs: " << data.pairs.size() << " (" << data.matches() << " matches) from " << data.views.size()
      << " views; trained on " << n << " (" << matches << " matches), " << np << " patches.\n"
      << "// Training FPR at 95% recall: " << fixed(train_fpr95, 4) << ".\n"
      << "// Per bit, J under the boosting weights / the weak learners it uses:\n";
  for (int k = 0; k < kBits; k += 8) {
    out << "//  ";
    for (int j = k; j < k + 8; ++j)
      out << " " << j << ":" << fixed(report[static_cast<std::size_t>(j)].j, 3) << "/"
          << report[static_cast<std::size_t>(j)].learners;
    out << "\n";
  }
  out << "constexpr std::uint64_t kBinBoostHash = 0x" << vf::hash_hex(learned.hash) << "ULL;\n"
      << "// {x0, y0, x1, y1, orientation, threshold, weight}: " << opt.learners << " per bit, bit 0 first.\n"
      << "constexpr BinBoostWeak kBinBoostWeak[] = {\n";
  for (std::size_t i = 0; i < model.size(); ++i) {
    const vf::BinBoostWeak& q = model[i];
    out << "  {" << int{q.x0} << ", " << int{q.y0} << ", " << int{q.x1} << ", " << int{q.y1} << ", "
        << int{q.orientation} << ", " << hex_float(q.threshold) << ", " << hex_float(q.weight) << "},";
    out << (i % d == 0 ? "  // bit " + std::to_string(i / d) : std::string()) << "\n";
  }
  out << "};\n// bit k = 1 iff sum_j b_kj h_kj > bias[k].\nconstexpr float kBinBoostBias[] = {\n ";
  for (std::size_t k = 0; k < bias.size(); ++k)
    out << " " << hex_float(bias[k]) << (k + 1 < bias.size() ? "," : "") << ((k + 1) % 8 == 0 ? "\n " : "");
  out << "};\n";

  vpr::learn::write_table(opt.output, out.str());
}

}  // namespace

int main(int argc, char** argv) {
  vpr::cli::Tool tool("vpr-learn-binboost",
                      "Learns the BinBoost-064 model and writes it as a C++ table (lib/vpr/features/models/README.md)");
  Options o;
  CLI::App& app = tool.app();
  vpr::learn::add_learner_options(tool, o, 1, 2);
  vpr::learn::add_bounded(app, "--views", o.views, "random views of every image", 1, 10000000);
  vpr::learn::add_bounded(app, "--max-keypoints", o.max_keypoints,
                          "keypoints per image (vpr-extract's, strongest first)", 1, 10000000);
  vpr::learn::add_bounded(app, "--max-pairs", o.max_pairs, "matches kept (and as many non-matches)", 1, 10000000);
  vpr::learn::add_bounded(app, "--learners", o.learners, "weak learners per bit at most", 1, 255);
  vpr::learn::add_bounded(app, "--pool", o.pool, "weak-learner features in the pool", 1, 10000000);
  vpr::learn::add_bounded(app, "--candidates", o.candidates, "features drawn from the pool per boosting step", 1,
                          10000000);
  app.add_option("--shrinkage", o.shrinkage, "gamma = shrinkage x atanh(J) in the weight update")
      ->capture_default_str();
  vpr::learn::add_pair_option(app, o.pair_words);
  return tool.run(argc, argv, [&] { learn(tool, o); });
}

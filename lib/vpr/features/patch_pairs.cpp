#include <vpr/features/patch_pairs.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>

namespace vpr::features {

namespace {

// Jacobian of H at (x, y), by central differences of one pixel.
cv::Matx22d jacobian(const cv::Matx33d& H, double x, double y) {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0, x2 = 0, y2 = 0, x3 = 0, y3 = 0;
  cv::Matx22d J = cv::Matx22d::zeros();
  if (!project_point(H, x - 0.5, y, x0, y0) || !project_point(H, x + 0.5, y, x1, y1) ||
      !project_point(H, x, y - 0.5, x2, y2) || !project_point(H, x, y + 0.5, x3, y3))
    return J;
  J(0, 0) = x1 - x0;
  J(1, 0) = y1 - y0;
  J(0, 1) = x3 - x2;
  J(1, 1) = y3 - y2;
  return J;
}

bool has_frame(const cv::KeyPoint& k) { return k.size > 0 && k.angle >= 0; }

double angle_difference_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

}  // namespace

double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

Transformation random_transformation(cv::Size size, const WarpSampling& s, std::mt19937_64& rng) {
  auto symmetric = [&](double max) { return (2.0 * uniform01(rng) - 1.0) * max; };
  auto log_uniform = [&](double max) { return std::exp(symmetric(std::log(max))); };
  const double degrees = symmetric(s.max_rotation_deg);
  const double scale = log_uniform(s.max_scale);
  const double px = symmetric(s.max_perspective), py = symmetric(s.max_perspective);
  const double dx = symmetric(s.max_shift_px), dy = symmetric(s.max_shift_px);
  const double blur = uniform01(rng) * s.max_blur_sigma;
  const double gain = log_uniform(s.max_gain);
  const double offset = symmetric(s.max_offset);
  const double noise = uniform01(rng) * s.max_noise_sigma;
  const std::uint64_t noise_seed = rng();

  const double cx = (size.width - 1) / 2.0, cy = (size.height - 1) / 2.0;
  const double r = degrees * std::numbers::pi / 180.0;
  const double c = std::cos(r) * scale, sn = std::sin(r) * scale;
  // Centre to the origin, rotate + scale (counter-clockwise on screen, as rotation_about_centre),
  // perspective, back to the centre, shift.
  const cv::Matx33d to_origin(1, 0, -cx, 0, 1, -cy, 0, 0, 1);
  const cv::Matx33d linear(c, sn, 0, -sn, c, 0, px, py, 1);
  const cv::Matx33d back(1, 0, cx + dx, 0, 1, cy + dy, 0, 0, 1);
  Transformation t;
  t.H = back * linear * to_origin;
  t.H = t.H * (1.0 / t.H(2, 2));
  t.photometric.blur_sigma = blur < 0.3 ? 0.0 : blur;
  t.photometric.gain = gain;
  t.photometric.offset = offset;
  t.photometric.noise_sigma = noise;
  t.photometric.noise_seed = noise_seed;
  t.name = "random";
  return t;
}

std::size_t PatchPairs::matches() const {
  return static_cast<std::size_t>(std::count_if(pairs.begin(), pairs.end(), [](const Pair& p) { return p.match; }));
}

void add_view_pair(PatchPairs& out, const cv::Mat& a, const cv::Mat& b, const cv::Matx33d& H, const KeypointFn& detect,
                   const PairOptions& o, std::mt19937_64& rng) {
  if (a.empty() || b.empty() || a.type() != CV_8UC1 || b.type() != CV_8UC1)
    throw UsageError("add_view_pair: expected two 8-bit grayscale images");
  if (!(o.tolerance_px > 0) || !(o.max_size_ratio >= 1) || !(o.max_angle_deg > 0) ||
      !(o.negative_min_px > o.tolerance_px) || !(o.negative_max_px > o.negative_min_px))
    throw UsageError("add_view_pair: bad pair options");
  const auto view_a = static_cast<std::uint32_t>(out.views.size());
  const auto view_b = view_a + 1;
  out.views.push_back({a, detect(a)});
  out.views.push_back({b, detect(b)});
  const std::vector<cv::KeyPoint>& ka = out.views[view_a].keypoints;
  const std::vector<cv::KeyPoint>& kb = out.views[view_b].keypoints;
  if (kb.empty()) return;
  std::vector<bool> taken(kb.size(), false);
  const double tol2 = o.tolerance_px * o.tolerance_px;
  const double neg_min2 = o.negative_min_px * o.negative_min_px;
  const double neg_max2 = o.negative_max_px * o.negative_max_px;
  std::vector<std::size_t> band;
  const double max_log_size = std::log(o.max_size_ratio);
  std::size_t found = 0;
  for (std::size_t i = 0; i < ka.size() && found < o.max_matches_per_view; ++i) {
    const cv::KeyPoint& k = ka[i];
    double px = 0, py = 0;
    if (!project_point(H, k.pt.x, k.pt.y, px, py) || !inside_image(b.size(), px, py)) continue;
    std::size_t best = kb.size();
    double best_d2 = tol2;
    band.clear();
    for (std::size_t j = 0; j < kb.size(); ++j) {
      const double dx = static_cast<double>(kb[j].pt.x) - px, dy = static_cast<double>(kb[j].pt.y) - py;
      const double d2 = dx * dx + dy * dy;
      if (d2 <= best_d2 && (best == kb.size() || d2 < best_d2)) {
        best = j;
        best_d2 = d2;
      }
      if (d2 > neg_min2 && d2 <= neg_max2) band.push_back(j);
    }
    if (best == kb.size() || taken[best]) continue;
    const cv::KeyPoint& m = kb[best];
    if (has_frame(k) && has_frame(m)) {
      const cv::Matx22d J = jacobian(H, k.pt.x, k.pt.y);
      const double s = std::sqrt(std::abs(cv::determinant(J)));
      if (!(s > 0) ||
          std::abs(std::log(static_cast<double>(m.size) / (s * static_cast<double>(k.size)))) > max_log_size)
        continue;
      const double r = static_cast<double>(k.angle) * std::numbers::pi / 180.0;
      const cv::Vec2d d = J * cv::Vec2d(std::cos(r), std::sin(r));
      double expected = std::atan2(d[1], d[0]) * 180.0 / std::numbers::pi;
      if (expected < 0) expected += 360.0;
      if (angle_difference_deg(expected, static_cast<double>(m.angle)) > o.max_angle_deg) continue;
    }
    // A non-match for this keypoint: a random keypoint of B elsewhere in the scene, but nearby.
    if (band.empty()) continue;
    const std::size_t other = band[static_cast<std::size_t>(rng() % band.size())];
    taken[best] = true;
    ++found;
    out.pairs.push_back({view_a, static_cast<std::uint32_t>(i), view_b, static_cast<std::uint32_t>(best), true});
    out.pairs.push_back({view_a, static_cast<std::uint32_t>(i), view_b, static_cast<std::uint32_t>(other), false});
  }
}

PatchPairs make_patch_pairs(const std::vector<cv::Mat>& images, int views, const WarpSampling& sampling,
                            const std::vector<RealPair>& real, const KeypointFn& detect, const PairOptions& options,
                            std::uint64_t seed, unsigned threads, const ProgressFn& progress) {
  if (views < 0) throw UsageError("make_patch_pairs: negative number of views");
  struct Job {
    const cv::Mat* image = nullptr;
    Transformation t;
    const RealPair* pair = nullptr;
    std::uint64_t seed = 0;
  };
  std::mt19937_64 rng(seed);
  std::vector<Job> jobs;
  for (const cv::Mat& image : images)
    for (int v = 0; v < views; ++v) {
      Job j;
      j.image = &image;
      j.t = random_transformation(image.size(), sampling, rng);
      j.seed = rng();
      jobs.push_back(std::move(j));
    }
  for (const RealPair& p : real) {
    Job j;
    j.pair = &p;
    j.seed = rng();
    jobs.push_back(std::move(j));
  }
  PatchPairs out;
  const std::function<PatchPairs(std::size_t)> produce = [&](std::size_t i) {
    const Job& j = jobs[i];
    PatchPairs part;
    std::mt19937_64 local(j.seed);
    if (j.pair)
      add_view_pair(part, j.pair->first, j.pair->second, j.pair->H, detect, options, local);
    else
      add_view_pair(part, *j.image, warp_image(*j.image, j.t), j.t.H, detect, options, local);
    return part;
  };
  const std::function<void(std::size_t, PatchPairs &&)> consume = [&](std::size_t i, PatchPairs&& part) {
    const auto offset = static_cast<std::uint32_t>(out.views.size());
    for (auto& v : part.views) out.views.push_back(std::move(v));
    for (auto p : part.pairs) {
      p.view_a += offset;
      p.view_b += offset;
      out.pairs.push_back(p);
    }
    if (progress) progress(i + 1, jobs.size());
  };
  parallel_ordered<PatchPairs>(jobs.size(), threads, 0, produce, consume);
  return out;
}

double fpr_at_recall(std::vector<double> match_distances, const std::vector<double>& non_match_distances,
                     double recall) {
  if (match_distances.empty() || non_match_distances.empty())
    throw UsageError("fpr_at_recall: needs matches and non-matches");
  if (!(recall > 0 && recall <= 1)) throw UsageError("fpr_at_recall: recall must be in (0, 1]");
  std::sort(match_distances.begin(), match_distances.end());
  const auto need = static_cast<std::size_t>(std::ceil(recall * static_cast<double>(match_distances.size()) - 1e-9));
  const double threshold = match_distances[std::max<std::size_t>(need, 1) - 1];
  const auto accepted =
      std::count_if(non_match_distances.begin(), non_match_distances.end(), [&](double d) { return d <= threshold; });
  return static_cast<double>(accepted) / static_cast<double>(non_match_distances.size());
}

}  // namespace vpr::features

// Robust geometric models of verify.hpp through OpenCV calib3d, and one verified pair.
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/verify/verify.hpp>

namespace vpr::verify {

namespace {

template <class E>
E parse_enum(const std::string& text, const std::string& what, std::initializer_list<std::pair<const char*, E>> known) {
  std::string list;
  for (const auto& [name, value] : known) {
    if (text == name) return value;
    list += (list.empty() ? "" : " | ") + std::string(name);
  }
  throw UsageError(what + ": '" + text + "' is not one of " + list);
}

// SplitMix64 finaliser: mixes the name hash and the seed into well-spread bits.
std::uint64_t mix(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// FNV-1a over the bytes of `text`, continuing from `h`.
std::uint64_t fnv1a(std::uint64_t h, std::string_view text) {
  for (const char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= 0x100000001b3ULL;
  }
  return h;
}

}  // namespace

Model parse_model(const std::string& text, const std::string& what) {
  return parse_enum<Model>(text, what,
                           {{"homography", Model::homography},
                            {"fundamental", Model::fundamental},
                            {"essential", Model::essential},
                            {"affine", Model::affine}});
}

std::string to_string(Model model) {
  switch (model) {
    case Model::homography:
      return "homography";
    case Model::fundamental:
      return "fundamental";
    case Model::essential:
      return "essential";
    case Model::affine:
      return "affine";
  }
  return "?";
}

Estimator parse_estimator(const std::string& text, const std::string& what) {
  return parse_enum<Estimator>(text, what, {{"usac", Estimator::usac}, {"ransac", Estimator::ransac}});
}

std::string to_string(Estimator estimator) { return estimator == Estimator::usac ? "usac" : "ransac"; }

Score parse_score(const std::string& text, const std::string& what) {
  return parse_enum<Score>(text, what, {{"inliers", Score::inliers}, {"fraction", Score::fraction}});
}

std::string to_string(Score score) { return score == Score::inliers ? "inliers" : "fraction"; }

std::size_t minimal_sample(Model model) {
  switch (model) {
    case Model::homography:
      return 4;
    case Model::fundamental:
      return 7;
    case Model::essential:
      return 5;
    case Model::affine:
      return 3;
  }
  return 0;
}

namespace {

// A pinhole camera the estimator can use: fx, fy in [kMinFocal, kMaxFocal] pixels, cx, cy within
// kMaxPrincipal pixels of the image origin. OpenCV divides the epipolar threshold by the mean focal
// length and image coordinates by fx, fy: a focal length of 1e-300 makes every normalised point
// overflow and every pair 0 inliers, without an error. 1 pixel is a field of view of 179.7 degrees
// across 640 pixels; 1e6 pixels is past any lens on any sensor (an 800 mm lens on 3.76 um pixels:
// 2.1e5), and a principal point 1e6 pixels off is far outside any image.
constexpr double kMinFocal = 1, kMaxFocal = 1e6, kMaxPrincipal = 1e6;

void check_camera(const Camera& c, const std::string& what) {
  const auto out = [&](const char* field, double v, const std::string& range) {
    throw UsageError(what + ": " + field + " = " + nlohmann::json(v).dump() + " is out of range " + range +
                     " (fx,fy,cx,cy in pixels: focal lengths in [1, 1e6], principal point in [-1e6, 1e6])");
  };
  if (!(c.fx >= kMinFocal && c.fx <= kMaxFocal)) out("fx", c.fx, "[1, 1e6]");
  if (!(c.fy >= kMinFocal && c.fy <= kMaxFocal)) out("fy", c.fy, "[1, 1e6]");
  if (!(std::abs(c.cx) <= kMaxPrincipal)) out("cx", c.cx, "[-1e6, 1e6]");
  if (!(std::abs(c.cy) <= kMaxPrincipal)) out("cy", c.cy, "[-1e6, 1e6]");
}

}  // namespace

Camera parse_camera(const std::string& text, const std::string& what) {
  const auto parts = split(text, ',');
  std::array<double, 4> v{};
  bool ok = parts.size() == 4;
  for (std::size_t k = 0; ok && k < 4; ++k) {
    const auto x = parse_number<double>(parts[k]);
    ok = x.has_value();
    if (ok) v[k] = *x;
  }
  if (!ok) throw UsageError(what + ": '" + text + "' is not fx,fy,cx,cy (four finite numbers, pixels)");
  const Camera c{v[0], v[1], v[2], v[3]};
  check_camera(c, what + " '" + text + "'");
  return c;
}

void check(const ModelOptions& o) {
  if (!(o.inlier_px > 0)) throw UsageError("--inlier-px must be positive");
  if (!(o.confidence > 0 && o.confidence < 1)) throw UsageError("--confidence must be in (0, 1)");
  if (o.max_iterations < 1) throw UsageError("--max-iterations must be at least 1");
  if (o.model == Model::essential && !o.camera) throw UsageError("--model essential needs --camera fx,fy,cx,cy");
  if (o.model != Model::essential && o.camera) throw UsageError("--camera is for --model essential");
  if (o.camera) check_camera(*o.camera, "--camera");
}

std::uint64_t pair_seed(std::uint64_t seed, std::string_view query, std::string_view reference) {
  std::uint64_t h = fnv1a(0xcbf29ce484222325ULL, query);
  h = fnv1a(h ^ 0xff, reference);  // 0xff never occurs in UTF-8: "ab"+"c" and "a"+"bc" differ
  return mix(h ^ mix(seed));
}

Estimate estimate(const std::vector<std::array<float, 2>>& query, const std::vector<std::array<float, 2>>& reference,
                  const ModelOptions& o, std::uint64_t seed) {
  if (query.size() != reference.size()) throw Error("verify::estimate: correspondence lists differ in length");
  Estimate e;
  const std::size_t n = query.size();
  e.inlier.assign(n, false);
  if (n < minimal_sample(o.model)) return e;
  std::vector<cv::Point2f> a(n), b(n);
  for (std::size_t k = 0; k < n; ++k) {
    a[k] = {query[k][0], query[k][1]};
    b[k] = {reference[k][0], reference[k][1]};
  }
  // cv::RNG takes a 64-bit state, USAC an int: both from the pair's seed. theRNG() is per thread, so
  // setting it here makes RANSAC's draws those of this pair whatever thread runs it.
  cv::theRNG().state = seed == 0 ? 1 : seed;  // state 0 would be replaced by OpenCV's default
  cv::UsacParams usac;
  usac.confidence = o.confidence;
  usac.maxIterations = o.max_iterations;
  usac.threshold = o.inlier_px;
  usac.isParallel = false;
  usac.randomGeneratorState = static_cast<int>(seed & 0x7fffffffU);
  const bool ransac = o.estimator == Estimator::ransac;
  cv::Mat mask, m;
  try {
    switch (o.model) {
      case Model::homography:
        m = ransac ? cv::findHomography(a, b, cv::RANSAC, o.inlier_px, mask, o.max_iterations, o.confidence)
                   : cv::findHomography(a, b, mask, usac);
        break;
      case Model::fundamental:
        m = ransac ? cv::findFundamentalMat(a, b, cv::FM_RANSAC, o.inlier_px, o.confidence, o.max_iterations, mask)
                   : cv::findFundamentalMat(a, b, mask, usac);
        break;
      case Model::essential: {
        const cv::Matx33d k(o.camera->fx, 0, o.camera->cx, 0, o.camera->fy, o.camera->cy, 0, 0, 1);
        if (ransac) {
          m = cv::findEssentialMat(a, b, cv::Mat(k), cv::RANSAC, o.confidence, o.inlier_px, o.max_iterations, mask);
        } else {
          m = cv::findEssentialMat(a, b, cv::Mat(k), cv::Mat(k), cv::noArray(), cv::noArray(), mask, usac);
        }
        break;
      }
      case Model::affine:
        m = ransac ? cv::estimateAffine2D(a, b, mask, cv::RANSAC, o.inlier_px,
                                          static_cast<std::size_t>(o.max_iterations), o.confidence)
                   : cv::estimateAffine2D(a, b, mask, usac);
        break;
    }
  } catch (const cv::Exception&) {
    return e;  // a degenerate sample set OpenCV refuses: no model, no inliers
  }
  // findFundamentalMat/findEssentialMat may stack several solutions: the first is the best.
  if (m.empty() || mask.empty() || m.cols != 3 || m.rows < 2) return e;
  std::array<double, 9> h{0, 0, 0, 0, 0, 0, 0, 0, 1};
  cv::Mat md;
  m.convertTo(md, CV_64F);
  for (int r = 0; r < std::min(3, md.rows); ++r)
    for (int c = 0; c < 3; ++c) h[static_cast<std::size_t>(r * 3 + c)] = md.at<double>(r, c);
  for (const double x : h)
    if (!std::isfinite(x)) return e;
  const cv::Mat mk = mask.reshape(1, 1);
  for (std::size_t k = 0; k < n && k < static_cast<std::size_t>(mk.total()); ++k)
    if (mk.at<std::uint8_t>(0, static_cast<int>(k)) != 0) {
      e.inlier[k] = true;
      ++e.inliers;
    }
  if (e.inliers == 0) return Estimate{0, std::vector<bool>(n, false), std::nullopt};
  e.model = h;
  return e;
}

nlohmann::json Options::to_json() const {
  nlohmann::json j = {{"model", verify::to_string(model.model)},
                      {"estimator", verify::to_string(model.estimator)},
                      {"inlier_px", model.inlier_px},
                      {"confidence", model.confidence},
                      {"max_iterations", model.max_iterations},
                      {"threshold", match.threshold},
                      {"ratio", match.ratio},
                      {"with_cues", match.with_cues},
                      {"score", verify::to_string(score)},
                      {"seed", seed}};
  if (model.camera) j["camera"] = {model.camera->fx, model.camera->fy, model.camera->cx, model.camera->cy};
  return j;
}

PairResult verify_pair(const Matcher& matcher, const ImageRecord& query, const BitMatrix& query_rows,
                       const ImageRecord& reference, const BitMatrix& reference_rows, const Options& options,
                       Matcher::Scratch& scratch) {
  const std::vector<Match> matches = matcher.match(query_rows, reference_rows, options.match, scratch);
  std::vector<std::array<float, 2>> a, b;
  a.reserve(matches.size());
  b.reserve(matches.size());
  for (const Match& m : matches) {
    const Keypoint& p = query.keypoints[m.query];
    const Keypoint& q = reference.keypoints[m.reference];
    a.push_back({p.x, p.y});
    b.push_back({q.x, q.y});
  }
  PairResult r;
  r.matches = matches.size();
  r.estimate = estimate(a, b, options.model, pair_seed(options.seed, query.name, reference.name));
  const auto inliers = static_cast<double>(r.estimate.inliers);
  r.score = options.score == Score::inliers ? inliers
            : query.size() == 0             ? 0.0
                                            : inliers / static_cast<double>(query.size());
  return r;
}

}  // namespace vpr::verify

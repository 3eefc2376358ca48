// FREAK descriptor (Alahi et al., CVPR 2012); see freak.hpp for the definition implemented here.
#include "vpr/features/freak.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <iterator>
#include <numbers>
#include <string>

#include "vpr/core/error.hpp"
#include "vpr/features/image.hpp"

namespace vpr::features {
namespace {

constexpr FreakPair kPairs[] = {
#include "patterns/freak_pairs_512.inc"
};
static_assert(std::size(kPairs) == kFreakBits, "freak_pairs_512.inc must hold 512 pairs");

constexpr bool pairs_valid() {
  for (const FreakPair& p : kPairs) {
    if (p.a >= kFreakFields || p.b >= p.a) return false;
  }
  return true;
}
static_assert(pairs_valid(), "every learned pair must be (a, b) with 43 > a > b");

// Pattern geometry (freak.hpp): ring radii r_k = kOuterRadius * kRingRatio^k, sigma = kSigmaRatio * r.
constexpr double kRingRatio = 0.72;
constexpr double kSigmaRatio = 0.6;
constexpr double kOuterRadius = 1.0 / (1.0 + kSigmaRatio);  // the outer fields reach radius 1
constexpr int kOrientationRings = 5;
constexpr double kMinHalfSide = 0.5;    // pixels: a field's box is at least one pixel wide
constexpr double kTieTolerance = 1e-6;  // intensity levels; see freak.hpp (Bits)

using Fields = std::array<double, kFreakFields>;

std::array<FreakField, kFreakFields> make_pattern() {
  std::array<FreakField, kFreakFields> fields{};
  double radius = kOuterRadius;
  for (int ring = 0; ring < kFreakRings; ++ring) {
    const double offset = (ring % 2 == 0) ? 0.0 : std::numbers::pi / 6.0;
    for (int m = 0; m < 6; ++m) {
      const double angle = offset + static_cast<double>(m) * std::numbers::pi / 3.0;
      fields[static_cast<std::size_t>(6 * ring + m)] = {radius * std::cos(angle), radius * std::sin(angle),
                                                        kSigmaRatio * radius};
    }
    radius *= kRingRatio;
  }
  // `radius` is now r_6 * kRingRatio: the centre field continues the progression of sigmas.
  fields[kFreakFields - 1] = {0.0, 0.0, kSigmaRatio * radius};
  return fields;
}

const std::array<FreakField, kFreakFields>& pattern() {
  static const std::array<FreakField, kFreakFields> fields = make_pattern();
  return fields;
}

// In each of the 5 outer rings: the 3 diametrically opposite pairs, then the 6 pairs 120 degrees apart.
std::array<FreakPair, kFreakOrientationPairs> make_orientation_pairs() {
  std::array<FreakPair, kFreakOrientationPairs> pairs{};
  std::size_t n = 0;
  for (int ring = 0; ring < kOrientationRings; ++ring) {
    const int base = 6 * ring;
    for (int m = 0; m < 3; ++m) {
      pairs[n++] = {static_cast<std::uint8_t>(base + m), static_cast<std::uint8_t>(base + m + 3)};
    }
    for (int m = 0; m < 6; ++m) {
      pairs[n++] = {static_cast<std::uint8_t>(base + m), static_cast<std::uint8_t>(base + (m + 2) % 6)};
    }
  }
  return pairs;
}

const std::array<FreakPair, kFreakOrientationPairs>& orientation_pairs() {
  static const std::array<FreakPair, kFreakOrientationPairs> pairs = make_orientation_pairs();
  return pairs;
}

// Unit direction (P_a - P_b) / |P_a - P_b| of every orientation pair.
struct Direction {
  double x, y;
};
const std::array<Direction, kFreakOrientationPairs>& orientation_directions() {
  static const std::array<Direction, kFreakOrientationPairs> directions = [] {
    std::array<Direction, kFreakOrientationPairs> d{};
    const auto& fields = pattern();
    const auto& pairs = orientation_pairs();
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const FreakField& a = fields[pairs[i].a];
      const FreakField& b = fields[pairs[i].b];
      const double dx = a.x - b.x;
      const double dy = a.y - b.y;
      const double norm = std::hypot(dx, dy);
      d[i] = {dx / norm, dy / norm};
    }
    return d;
  }();
  return directions;
}

void check_params(const FreakParams& params) {
  if (!std::isfinite(params.pattern_scale) || !(params.pattern_scale > 0.0f)) {
    throw UsageError("FREAK: pattern_scale must be a positive number, got " + std::to_string(params.pattern_scale));
  }
}

// Integral image of the image, read as the continuous integral of the piecewise-constant image:
// pixel (i, j) covers [i - 0.5, i + 0.5] x [j - 0.5, j + 0.5].
class BoxSampler {
 public:
  explicit BoxSampler(const cv::Mat& gray) {
    cv::integral(gray, integral_, CV_64F);
    data_ = integral_.ptr<double>(0);
    stride_ = static_cast<std::ptrdiff_t>(integral_.step1());
  }

  // Mean of the image over [x - h, x + h] x [y - h, y + h]; the box must lie in
  // [-0.5, cols - 0.5] x [-0.5, rows - 0.5] (the border rule guarantees it).
  double mean(double x, double y, double h) const {
    const double u0 = x - h + 0.5;
    const double u1 = x + h + 0.5;
    const double v0 = y - h + 0.5;
    const double v1 = y + h + 0.5;
    const double sum = at(u1, v1) - at(u0, v1) - at(u1, v0) + at(u0, v0);
    return sum / (4.0 * h * h);
  }

 private:
  // Integral over [-0.5, u - 0.5] x [-0.5, v - 0.5]: exact by bilinear interpolation.
  double at(double u, double v) const {
    const double fu = std::floor(u);
    const double fv = std::floor(v);
    const double a = u - fu;
    const double b = v - fv;
    const double* p = data_ + static_cast<std::ptrdiff_t>(fv) * stride_ + static_cast<std::ptrdiff_t>(fu);
    // At the far edge (u == cols) a is 0 and p[1] would be outside: do not read it.
    const double top = (a > 0.0) ? (1.0 - a) * p[0] + a * p[1] : p[0];
    if (!(b > 0.0)) return top;
    const double* q = p + stride_;
    const double bottom = (a > 0.0) ? (1.0 - a) * q[0] + a * q[1] : q[0];
    return (1.0 - b) * top + b * bottom;
  }

  cv::Mat integral_;
  const double* data_ = nullptr;
  std::ptrdiff_t stride_ = 0;
};

// Pixels per pattern radius for this keypoint.
double scale_of(const cv::KeyPoint& kp, const FreakParams& params) {
  const double scale = static_cast<double>(params.pattern_scale);
  if (!params.scale_normalized) return scale;
  if (!std::isfinite(kp.size) || !(kp.size > 0.0f)) {
    throw UsageError("FREAK: a keypoint has size " + std::to_string(kp.size) +
                     "; scale-normalised FREAK needs sizes > 0 (or use scale_normalized = false)");
  }
  return scale * static_cast<double>(kp.size) / static_cast<double>(kFreakReferenceSize);
}

double half_side(const FreakField& field, double scale) { return std::max(field.sigma * scale, kMinHalfSide); }

// Samples the 43 fields of every keypoint whose pattern fits in the image, removing the others
// (order kept) and setting the angle when orientation_normalized. The one code path shared by
// Freak::compute() and freak_all_pairs().
std::vector<Fields> sample_fields(const cv::Mat& gray, std::vector<cv::KeyPoint>& keypoints,
                                  const FreakParams& params) {
  const auto& fields = pattern();
  const double max_x = static_cast<double>(gray.cols - 1);
  const double max_y = static_cast<double>(gray.rows - 1);

  // Validate every size before touching `keypoints`, so that a throw leaves them as they were.
  std::vector<double> scales;
  scales.reserve(keypoints.size());
  for (const cv::KeyPoint& kp : keypoints) scales.push_back(scale_of(kp, params));
  std::size_t kept = 0;
  for (std::size_t i = 0; i < keypoints.size(); ++i) {
    const cv::KeyPoint& kp = keypoints[i];
    const double scale = scales[i];
    if (!std::isfinite(kp.pt.x) || !std::isfinite(kp.pt.y)) continue;
    // A field's box spans at most |P| + h from the keypoint along each axis, whatever the rotation.
    double reach = 0.0;
    for (const FreakField& f : fields) reach = std::max(reach, std::hypot(f.x, f.y) * scale + half_side(f, scale));
    const double x = static_cast<double>(kp.pt.x);
    const double y = static_cast<double>(kp.pt.y);
    if (x - reach < 0.0 || y - reach < 0.0 || x + reach > max_x || y + reach > max_y) continue;
    scales[kept] = scale;
    keypoints[kept++] = kp;
  }
  keypoints.resize(kept);
  scales.resize(kept);
  std::vector<Fields> values(kept);
  if (kept == 0) return values;

  const BoxSampler sampler(gray);
  const auto& pairs = orientation_pairs();
  const auto& directions = orientation_directions();
  for (std::size_t k = 0; k < kept; ++k) {
    cv::KeyPoint& kp = keypoints[k];
    const double scale = scales[k];
    const double cx = static_cast<double>(kp.pt.x);
    const double cy = static_cast<double>(kp.pt.y);
    Fields& v = values[k];
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const FreakField& f = fields[i];
      v[i] = sampler.mean(cx + scale * f.x, cy + scale * f.y, half_side(f, scale));
    }
    if (!params.orientation_normalized) continue;

    double ox = 0.0;
    double oy = 0.0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      const double diff = v[pairs[i].a] - v[pairs[i].b];
      ox += diff * directions[i].x;
      oy += diff * directions[i].y;
    }
    ox /= static_cast<double>(kFreakOrientationPairs);
    oy /= static_cast<double>(kFreakOrientationPairs);
    const double theta = std::atan2(oy, ox);
    double degrees = theta * 180.0 / std::numbers::pi;
    if (degrees < 0.0) degrees += 360.0;
    float angle = static_cast<float>(degrees);
    if (angle >= 360.0f) angle = 0.0f;
    kp.angle = angle;

    const double c = std::cos(theta);
    const double s = std::sin(theta);
    for (std::size_t i = 0; i < fields.size(); ++i) {
      const FreakField& f = fields[i];
      const double px = scale * (c * f.x - s * f.y);
      const double py = scale * (s * f.x + c * f.y);
      v[i] = sampler.mean(cx + px, cy + py, half_side(f, scale));
    }
  }
  return values;
}

inline bool brighter(const Fields& v, std::size_t a, std::size_t b) { return v[a] - v[b] > kTieTolerance; }

inline void set_bit(std::uint8_t* row, std::size_t bit) {
  row[bit / 8] = static_cast<std::uint8_t>(row[bit / 8] | (1u << (bit % 8)));
}

}  // namespace

std::span<const FreakField> freak_pattern() noexcept { return pattern(); }

std::span<const FreakPair> freak_orientation_pairs() noexcept { return orientation_pairs(); }

std::span<const FreakPair> freak_pairs() noexcept { return {kPairs, std::size(kPairs)}; }

int freak_pair_index(int a, int b) {
  if (a < 1 || a >= kFreakFields || b < 0 || b >= a) {
    throw UsageError("FREAK: no pair (" + std::to_string(a) + ", " + std::to_string(b) +
                     "): a pair is (a, b) with 43 > a > b >= 0");
  }
  return a * (a - 1) / 2 + b;
}

cv::Mat freak_all_pairs(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, const FreakParams& params) {
  check_params(params);
  const cv::Mat gray = checked_gray(image, "FREAK");
  const std::vector<Fields> values = sample_fields(gray, keypoints, params);
  cv::Mat out(static_cast<int>(values.size()), (kFreakAllPairs + 7) / 8, CV_8U, cv::Scalar(0));
  for (std::size_t k = 0; k < values.size(); ++k) {
    std::uint8_t* row = out.ptr<std::uint8_t>(static_cast<int>(k));
    std::size_t bit = 0;
    for (std::size_t a = 1; a < kFreakFields; ++a) {
      for (std::size_t b = 0; b < a; ++b, ++bit) {
        if (brighter(values[k], a, b)) set_bit(row, bit);
      }
    }
  }
  return out;
}

Freak::Freak(bool orientation_normalized, bool scale_normalized, float pattern_scale)
    : Freak(FreakParams{orientation_normalized, scale_normalized, pattern_scale}) {}

Freak::Freak(const FreakParams& params) : params_(params) { check_params(params_); }

cv::Ptr<Freak> Freak::create(bool orientation_normalized, bool scale_normalized, float pattern_scale) {
  return cv::makePtr<Freak>(orientation_normalized, scale_normalized, pattern_scale);
}

void Freak::compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) {
  const cv::Mat gray = checked_gray(image, "FREAK");
  const std::vector<Fields> values = sample_fields(gray, keypoints, params_);
  descriptors.create(static_cast<int>(values.size()), descriptorSize(), CV_8U);
  if (values.empty()) return;
  cv::Mat out = descriptors.getMat();
  out.setTo(cv::Scalar(0));
  for (std::size_t k = 0; k < values.size(); ++k) {
    std::uint8_t* row = out.ptr<std::uint8_t>(static_cast<int>(k));
    for (std::size_t bit = 0; bit < std::size(kPairs); ++bit) {
      if (brighter(values[k], kPairs[bit].a, kPairs[bit].b)) set_bit(row, bit);
    }
  }
}

void Freak::detectAndCompute(cv::InputArray image, cv::InputArray /*mask*/, std::vector<cv::KeyPoint>& keypoints,
                             cv::OutputArray descriptors, bool useProvidedKeypoints) {
  if (!useProvidedKeypoints) {
    throw UsageError("FREAK is a descriptor only: detect keypoints first (e.g. with FAST) and call compute()");
  }
  compute(image, keypoints, descriptors);
}

}  // namespace vpr::features

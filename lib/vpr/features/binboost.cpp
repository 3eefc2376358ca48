// BinBoost (Trzcinski et al., CVPR 2013); see binboost.hpp for the definition implemented here.
#include "vpr/features/binboost.hpp"

#include <algorithm>
#include <bit>
#include <iterator>

#include "vpr/core/error.hpp"
#include "vpr/features/image.hpp"

namespace vpr::features {
namespace {

// The learned model: kBinBoostHash, kBinBoostWeak[] (64 bits x d weak learners) and kBinBoostBias[64].
#include "models/binboost_064.inc"

static_assert(std::size(kBinBoostWeak) % kBinBoostBits == 0, "binboost_064.inc: not d learners per bit");
static_assert(std::size(kBinBoostBias) == kBinBoostBits, "binboost_064.inc: not one bias per bit");

const BinBoostModel kModel{kBinBoostHash, static_cast<int>(std::size(kBinBoostWeak) / kBinBoostBits),
                           std::span<const BinBoostWeak>(kBinBoostWeak), std::span<const float>(kBinBoostBias)};

constexpr int kAxis = 256;      // weight of the axis orientations
constexpr int kDiagonal = 362;  // weight of the diagonal ones: 256 sqrt 2, rounded

}  // namespace

const BinBoostModel& binboost_model() { return kModel; }

std::uint64_t binboost_hash(std::span<const BinBoostWeak> weak, std::span<const float> bias) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  auto byte = [&](std::uint32_t b) {
    h ^= b & 0xFFu;
    h *= 0x100000001b3ULL;
  };
  auto add = [&](float f) {
    const auto u = std::bit_cast<std::uint32_t>(f);
    for (int b = 0; b < 4; ++b) byte(u >> (8 * b));
  };
  for (const BinBoostWeak& w : weak) {
    for (const std::uint8_t b : {w.x0, w.y0, w.x1, w.y1, w.orientation}) byte(b);
    add(w.threshold);
    add(w.weight);
  }
  for (const float b : bias) add(b);
  return h;
}

void BinBoostPatch::compute(const cv::Mat& smoothed, int cx, int cy) {
  constexpr int kHalf = kBinBoostPatch / 2;
  compute_region(smoothed, cx - kHalf, cy - kHalf, kBinBoostPatch, kBinBoostPatch);
  select(cx, cy);
}

void BinBoostPatch::compute_region(const cv::Mat& smoothed, int left, int top, int width, int height) {
  left_ = left;
  top_ = top;
  stride_ = width + 1;
  const std::size_t size = static_cast<std::size_t>(stride_) * static_cast<std::size_t>(height + 1) * kPlanes;
  if (integral_.size() < size) integral_.resize(size);
  // Row 0 and column 0 of every plane (the planes interleaved: kPlanes values per pixel).
  std::fill_n(integral_.data(), stride_ * kPlanes, std::int64_t{0});
  for (int y = 1; y <= height; ++y) std::fill_n(integral_.data() + y * stride_ * kPlanes, kPlanes, std::int64_t{0});
  const auto stride = static_cast<std::ptrdiff_t>(smoothed.step1());
  for (int y = 0; y < height; ++y) {
    const std::int32_t* r = smoothed.ptr<std::int32_t>(top + y) + left;
    const std::int32_t* up = r - stride;
    const std::int32_t* down = r + stride;
    std::int64_t row[kPlanes] = {};
    std::int64_t* out = integral_.data() + ((y + 1) * stride_ + 1) * kPlanes;
    const std::int64_t* above = out - stride_ * kPlanes;
    for (int x = 0; x < width; ++x, out += kPlanes, above += kPlanes) {
      // Sobel: x right, y down (at most 4 x 255 x 65536 in magnitude: 32 bits suffice).
      const std::int64_t gx = (up[x + 1] + 2 * r[x + 1] + down[x + 1]) - (up[x - 1] + 2 * r[x - 1] + down[x - 1]);
      const std::int64_t gy = (down[x - 1] + 2 * down[x] + down[x + 1]) - (up[x - 1] + 2 * up[x] + up[x + 1]);
      // The gradient as a non-negative combination of the two orientations that bound it (an axis u
      // and a diagonal (u + v) / sqrt 2): a u + b (u + v) / sqrt 2 with a = |major| - |minor| and
      // b = sqrt 2 |minor|, in units of 1/256. Without branches: an axis gets the excess of its
      // component over the other one's magnitude, a diagonal the smaller of its two components.
      const std::int64_t ax = gx < 0 ? -gx : gx, ay = gy < 0 ? -gy : gy;
      constexpr std::int64_t z = 0;
      const std::int64_t e0 = kAxis * std::max(z, gx - ay), e4 = kAxis * std::max(z, -gx - ay);
      const std::int64_t e2 = kAxis * std::max(z, gy - ax), e6 = kAxis * std::max(z, -gy - ax);
      const std::int64_t e1 = kDiagonal * std::max(z, std::min(gx, gy)),
                         e3 = kDiagonal * std::max(z, std::min(-gx, gy));
      const std::int64_t e5 = kDiagonal * std::max(z, std::min(-gx, -gy)),
                         e7 = kDiagonal * std::max(z, std::min(gx, -gy));
      row[0] += e0;
      row[1] += e1;
      row[2] += e2;
      row[3] += e3;
      row[4] += e4;
      row[5] += e5;
      row[6] += e6;
      row[7] += e7;
      row[8] += e0 + e1 + e2 + e3 + e4 + e5 + e6 + e7;
      for (int p = 0; p < kPlanes; ++p) out[p] = above[p] + row[p];
    }
  }
}

std::int64_t BinBoostPatch::sum(int plane, int x0, int y0, int x1, int y1) const {
  const std::int64_t* p = integral_.data() + at_ + plane;
  return p[(y1 * stride_ + x1) * kPlanes] - p[(y0 * stride_ + x1) * kPlanes] - p[(y1 * stride_ + x0) * kPlanes] +
         p[(y0 * stride_ + x0) * kPlanes];
}

void BinBoostPatch::select(int cx, int cy) {
  constexpr int kHalf = kBinBoostPatch / 2;
  at_ = ((cy - kHalf - top_) * stride_ + (cx - kHalf - left_)) * kPlanes;
}

float BinBoostPatch::phi(int x0, int y0, int x1, int y1, int orientation) const {
  // Orientations 8..15: the same energies as 0..7, normalised by the whole patch's energy.
  const bool whole = orientation >= kBinBoostOrientations;
  const std::int64_t total = whole ? sum(kBinBoostOrientations, 0, 0, kBinBoostPatch, kBinBoostPatch)
                                   : sum(kBinBoostOrientations, x0, y0, x1, y1);
  if (total <= 0) return 0.0f;
  const int e = whole ? orientation - kBinBoostOrientations : orientation;
  return static_cast<float>(static_cast<double>(sum(e, x0, y0, x1, y1)) / static_cast<double>(total));
}

void binboost_bits(const BinBoostModel& model, const BinBoostPatch& patch, std::uint8_t* out) {
  const auto d = static_cast<std::size_t>(model.learners_per_bit);
  for (int i = 0; i < kBinBoostBits / 8; ++i) out[i] = 0;
  for (std::size_t k = 0; k < static_cast<std::size_t>(kBinBoostBits); ++k) {
    double s = 0.0;
    for (const BinBoostWeak& w : model.weak.subspan(k * d, d)) {
      if (w.weight == 0.0f) continue;  // adds nothing (s + 0 == s)
      const bool low = patch.phi(w.x0, w.y0, w.x1, w.y1, w.orientation) <= w.threshold;
      s += low ? static_cast<double>(w.weight) : -static_cast<double>(w.weight);
    }
    if (s > static_cast<double>(model.bias[k])) out[k / 8] = static_cast<std::uint8_t>(out[k / 8] | (1u << (k % 8)));
  }
}

WarpSampling binboost_sampling() { return WarpSampling{}; }

BinBoost::BinBoost(const BinBoostModel& model) : model_(model) {}

cv::Ptr<BinBoost> BinBoost::create() { return cv::makePtr<BinBoost>(binboost_model()); }

void BinBoost::compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) {
  const cv::Mat gray = checked_gray(image, "BinBoost");
  const std::vector<cv::Point> pixels =
      keep_keypoints_inside(keypoints, gray.size(), kBinBoostBorder, kBinBoostBorder - 1);
  const std::size_t kept = keypoints.size();
  descriptors.create(static_cast<int>(kept), descriptorSize(), CV_8U);
  if (kept == 0) return;
  cv::Mat out = descriptors.getMat();
  const cv::Mat smoothed = smooth_exact(gray);
  // Patches overlap: the integral images of a band of rows holding many keypoints cost less than
  // one set per keypoint. Bands of kBand rows of keypoint pixels, in order of y, each the bounding
  // box of its patches (so every pixel lies where a patch may be) and computed whole only where that
  // is cheaper than its patches one by one; the bits are the same either way (exact sums). Memory:
  // (kBand + 48) x (width + 48) x 72 bytes, 5.5 MB at 640 pixels wide.
  constexpr int kBand = 64;
  std::vector<std::size_t> order(kept);
  for (std::size_t k = 0; k < kept; ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return pixels[a].y != pixels[b].y ? pixels[a].y < pixels[b].y : a < b;
  });
  BinBoostPatch patch;
  for (std::size_t i = 0; i < kept;) {
    const int y0 = pixels[order[i]].y;
    int x_min = pixels[order[i]].x, x_max = x_min, y_max = y0;
    std::size_t j = i;
    for (; j < kept && pixels[order[j]].y < y0 + kBand; ++j) {
      x_min = std::min(x_min, pixels[order[j]].x);
      x_max = std::max(x_max, pixels[order[j]].x);
      y_max = pixels[order[j]].y;
    }
    const long width = x_max - x_min + kBinBoostPatch, height = y_max - y0 + kBinBoostPatch;
    const bool band = width * height < static_cast<long>(j - i) * kBinBoostPatch * kBinBoostPatch;
    if (band)
      patch.compute_region(smoothed, x_min - kBinBoostPatch / 2, y0 - kBinBoostPatch / 2, static_cast<int>(width),
                           static_cast<int>(height));
    for (; i < j; ++i) {
      const cv::Point& p = pixels[order[i]];
      if (band)
        patch.select(p.x, p.y);
      else
        patch.compute(smoothed, p.x, p.y);
      binboost_bits(model_, patch, out.ptr<std::uint8_t>(static_cast<int>(order[i])));
    }
  }
}

void BinBoost::detectAndCompute(cv::InputArray image, cv::InputArray /*mask*/, std::vector<cv::KeyPoint>& keypoints,
                                cv::OutputArray descriptors, bool useProvidedKeypoints) {
  if (!useProvidedKeypoints)
    throw UsageError("BinBoost is a descriptor only: detect keypoints first (e.g. with FAST) and call compute()");
  compute(image, keypoints, descriptors);
}

}  // namespace vpr::features

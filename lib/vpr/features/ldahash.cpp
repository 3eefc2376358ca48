// LDAHash (Strecha et al., PAMI 2012); see ldahash.hpp for the definition implemented here.
#include "vpr/features/ldahash.hpp"

#include <bit>
#include <cstdio>
#include <iterator>

#include "vpr/core/error.hpp"

namespace vpr::features {
namespace {

const LdaHashModel kModels[] = {
#include "models/ldahash_128.inc"
};

}  // namespace

const LdaHashModel& ldahash_model(const std::string& variant) {
  for (const LdaHashModel& m : kModels)
    if (variant == m.variant) return m;
  throw UsageError("LDAHash: unknown variant '" + variant + "' (expected lda or dif)");
}

std::string ldahash_model_name(const LdaHashModel& model) {
  return std::string("ldahash-") + model.variant + "-" + std::to_string(kLdaHashBits);
}

std::uint64_t ldahash_hash(const float* projection, const float* threshold) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  auto add = [&](float f) {
    const auto u = std::bit_cast<std::uint32_t>(f);
    for (int b = 0; b < 4; ++b) {
      h ^= (u >> (8 * b)) & 0xFFu;
      h *= 0x100000001b3ULL;
    }
  };
  for (int i = 0; i < kLdaHashBits * kSiftDims; ++i) add(projection[i]);
  for (int i = 0; i < kLdaHashBits; ++i) add(threshold[i]);
  return h;
}

std::string hash_hex(std::uint64_t hash) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(hash));
  return text;
}

void ldahash_bits(const LdaHashModel& model, const float* sift, std::uint8_t* out) {
  for (int i = 0; i < kLdaHashBits / 8; ++i) out[i] = 0;
  for (int i = 0; i < kLdaHashBits; ++i) {
    const float* p = model.projection + i * kSiftDims;
    double sum = 0.0;
    for (int j = 0; j < kSiftDims; ++j) sum += static_cast<double>(p[j]) * static_cast<double>(sift[j]);
    if (sum > static_cast<double>(model.threshold[i]))
      out[i / 8] = static_cast<std::uint8_t>(out[i / 8] | (1u << (i % 8)));
  }
}

WarpSampling ldahash_sampling() {
  WarpSampling s;
  s.max_rotation_deg = 180;
  return s;
}

cv::Ptr<cv::SIFT> ldahash_sift() { return cv::SIFT::create(); }

LdaHash::LdaHash(const LdaHashModel& model)
    : model_(model), sift_(ldahash_sift()), transposed_(kSiftDims * kLdaHashBits) {
  for (int i = 0; i < kLdaHashBits; ++i)
    for (int j = 0; j < kSiftDims; ++j)
      transposed_[static_cast<std::size_t>(j * kLdaHashBits + i)] =
          static_cast<double>(model.projection[i * kSiftDims + j]);
}

void LdaHash::bits(const float* sift, std::uint8_t* out) const {
  // The same sums as ldahash_bits, each in the order j = 0..127, so the same bits; with j outside
  // the 128 independent sums vectorise.
  double sum[kLdaHashBits] = {};
  for (int j = 0; j < kSiftDims; ++j) {
    const double x = static_cast<double>(sift[j]);
    const double* column = transposed_.data() + j * kLdaHashBits;
    for (int i = 0; i < kLdaHashBits; ++i) sum[i] += column[i] * x;
  }
  for (int i = 0; i < kLdaHashBits / 8; ++i) out[i] = 0;
  for (int i = 0; i < kLdaHashBits; ++i)
    if (sum[i] > static_cast<double>(model_.threshold[i]))
      out[i / 8] = static_cast<std::uint8_t>(out[i / 8] | (1u << (i % 8)));
}

cv::Ptr<LdaHash> LdaHash::create(const std::string& variant) { return cv::makePtr<LdaHash>(ldahash_model(variant)); }

void LdaHash::compute(cv::InputArray image, std::vector<cv::KeyPoint>& keypoints, cv::OutputArray descriptors) {
  if (image.empty() || image.type() != CV_8UC1)
    throw UsageError("LDAHash: the image must be non-empty 8-bit single-channel");
  if (keypoints.empty()) {
    descriptors.create(0, descriptorSize(), CV_8U);
    return;
  }
  cv::Mat sift;
  const std::size_t given = keypoints.size();
  sift_->compute(image, keypoints, sift);
  if (keypoints.size() != given || sift.rows != static_cast<int>(given) || sift.cols != kSiftDims ||
      sift.type() != CV_32F)
    throw Error("LDAHash: SIFT did not describe every keypoint");
  descriptors.create(sift.rows, descriptorSize(), CV_8U);
  cv::Mat out = descriptors.getMat();
  for (int r = 0; r < sift.rows; ++r) bits(sift.ptr<float>(r), out.ptr<std::uint8_t>(r));
}

void LdaHash::detectAndCompute(cv::InputArray image, cv::InputArray mask, std::vector<cv::KeyPoint>& keypoints,
                               cv::OutputArray descriptors, bool useProvidedKeypoints) {
  if (useProvidedKeypoints) {
    compute(image, keypoints, descriptors);
    return;
  }
  // SIFT's own keypoints, detected and described in one pass (one scale space instead of two).
  if (image.empty() || image.type() != CV_8UC1)
    throw UsageError("LDAHash: the image must be non-empty 8-bit single-channel");
  cv::Mat sift;
  sift_->detectAndCompute(image, mask, keypoints, sift);
  if (sift.rows != static_cast<int>(keypoints.size()) ||
      (sift.rows > 0 && (sift.cols != kSiftDims || sift.type() != CV_32F)))
    throw Error("LDAHash: SIFT did not describe every keypoint");
  if (!descriptors.needed()) return;
  descriptors.create(sift.rows, descriptorSize(), CV_8U);
  cv::Mat out = descriptors.getMat();
  for (int r = 0; r < sift.rows; ++r) bits(sift.ptr<float>(r), out.ptr<std::uint8_t>(r));
}

}  // namespace vpr::features

// Keypoint detection and binary description of one image (vpr-extract; docs/vpr-extract.md).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/params.hpp>

namespace vpr::features {

// A descriptor that --descriptor names, with its parameters (core/params.hpp): `brief:bits=512`.
struct DescriptorKind {
  std::string name;
  std::string default_detector;
  std::uint32_t bits = 0;  // the width without parameters
  std::string summary;     // one line for --help
  std::vector<Param> params;
};
// Every descriptor, in the order --help lists them.
const std::vector<DescriptorKind>& descriptor_kinds();
// Every descriptor, its summary and its parameters, one line each, for vpr-extract --help.
std::string descriptors_help();

struct ExtractorOptions {
  // NAME[:key=value,...]: orb, brisk, akaze, brief (bits=128|256|512), freak, ldahash (variant=lda|dif).
  std::string descriptor = "orb";
  // fast, orb, brisk, akaze, sift; empty = the descriptor's default (the paper's benchmark settings).
  std::string detector;
  std::uint32_t max_features = 1000;  // keep this many strongest keypoints (by response)
  int fast_threshold = 10;            // FAST detector (BRIEF, FREAK)
  int brisk_threshold = 20;           // BRISK detector (AGAST score threshold)
  double akaze_threshold = 1e-4;      // A-KAZE detector response threshold
  int orb_features = 0;               // ORB detector's own keypoint budget; 0 = 1.25 x max_features
};

// A validated extractor configuration. extract() is const and thread-safe: concurrent calls each
// take a detector/descriptor pair from a pool (made on first use: creating some OpenCV objects,
// BRISK's pattern for one, costs more than describing an image), so workers share one Extractor.
class Extractor {
 public:
  explicit Extractor(ExtractorOptions options);  // throws UsageError for bad names or values

  const std::string& type() const { return type_; }
  std::uint32_t bits() const { return bits_; }
  const std::string& detector() const { return detector_; }
  std::uint32_t max_features() const { return opt_.max_features; }
  // Every parameter that determines the output, for the descriptor set's header.
  nlohmann::json parameters() const;
  // The header of a set this extractor writes (history not included). A learned descriptor's type
  // is its model's name and hash prefix (e.g. "ldahash-lda-128.1a2b3c4d").
  Header header() const;

  // Detects keypoints, keeps the max_features strongest that the descriptor can describe (ties
  // broken by position, so the result is deterministic), and describes them. The record's id and
  // name are left for the caller.
  ImageRecord extract(const cv::Mat& gray) const;
  // The keypoints extract() would describe, in the same order (it describes them to know which the
  // descriptor keeps). The learners and the patch-pair tests detect with this.
  std::vector<cv::KeyPoint> keypoints(const cv::Mat& gray) const;

 private:
  ExtractorOptions opt_;
  void detect_describe(const cv::Mat& gray, std::vector<cv::KeyPoint>& kept, cv::Mat& kept_desc) const;
  std::string type_, detector_;
  std::string variant_, model_, model_hash_;  // learned descriptors: variant, model name, model hash
  std::uint32_t bits_ = 0;
  std::shared_ptr<struct EnginePool> pool_;
};

}  // namespace vpr::features

// Label maps for the semantic-label cue (paper sec. III; docs/vpr-segment.md): one class id per
// pixel, from a deterministic built-in colour/texture labeller or from an ONNX segmentation network
// run through OpenCV's dnn module.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include <vpr/image/limits.hpp>

namespace vpr::segment {

// A labeller: label() is const and safe to call from several threads at once.
class Labeller {
 public:
  virtual ~Labeller() = default;
  // An 8-bit single-channel map of `bgr`'s size (CV_8UC1), every value < classes().
  virtual cv::Mat label(const cv::Mat& bgr) const = 0;
  virtual unsigned classes() const = 0;
  virtual std::vector<std::string> class_names() const = 0;
  // How the maps are made ("labeller" and its parameters), for classes.json.
  virtual nlohmann::json description() const = 0;
};

// The built-in labeller's fixed parameters (docs/vpr-segment.md, "The built-in labeller").
struct BuiltinOptions {
  unsigned classes = 12;           // 2..256
  double sigma = 2.0;              // Gaussian smoothing of the colour, pixels
  double chroma_threshold = 15.0;  // CIE Lab chroma below this is grey
  double texture_sigma = 3.0;      // smoothing of the gradient magnitude, pixels
  double texture_threshold = 4.0;  // smoothed |grad L| (L units per pixel) at or above this is textured
};

// The colour/texture quantiser: thresholds are fixed, not per image, so a surface gets the same
// class in every image it appears in. Throws UsageError for classes outside 2..256.
std::unique_ptr<Labeller> make_builtin(const BuiltinOptions& options);

struct DnnOptions {
  std::string model;                      // .onnx file
  int input_width = 0, input_height = 0;  // 0 = each image's own size
  std::array<double, 3> mean{0, 0, 0};    // R, G, B, subtracted before scaling
  double scale = 1.0;
  bool swap_rb = false;                  // feed RGB (images are read as BGR)
  unsigned classes = 0;                  // 2..256, must equal the output's channel count
  std::vector<std::string> class_names;  // empty = "class_0", ...
};

// Loads the network (IoError for a missing file, FormatError for one OpenCV cannot read).
// label() throws FormatError if the output is not 1 x C x h x w with C == classes.
std::unique_ptr<Labeller> make_dnn(const DnnOptions& options);

// Reads one class name per line (blank lines and '#' comments ignored, blanks trimmed). IoError if
// unreadable; FormatError naming the line for a name check_name refuses (not UTF-8, a tab, ...).
std::vector<std::string> read_class_names(const std::string& path);

// Reads an image as 8-bit BGR (grey images are expanded) through vpr::image. IoError / FormatError
// naming the file (unknown format, damaged, past `limits`).
cv::Mat load_color(const std::string& path, const image::Limits& limits = {});

// The PNG encoding of an 8-bit single-channel map.
std::vector<unsigned char> encode_png(const cv::Mat& labels);

}  // namespace vpr::segment

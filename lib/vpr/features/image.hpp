// Image loading for the extractors (through vpr::image, the one image decoder).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/image/limits.hpp>

namespace vpr::features {

// Reads an image (PNG, JPEG, PNM, BMP, TIFF, WebP; vpr::image::load_mat) as 8-bit grayscale; colour is
// converted with OpenCV's grayscale decoding. Throws IoError if the file cannot be opened and
// FormatError if it is not a readable image (unknown format, damaged, more pixels than
// `limits.max_pixels`, more bytes than `limits.max_bytes`), both naming the file.
cv::Mat load_gray(const std::string& path, const image::Limits& limits = {});

// One entry of an image list: `name` as written (recorded in the descriptor set), `path` where to
// read it (relative entries are resolved against the list's folder).
struct ImageEntry {
  std::string name;
  std::string path;
};

// Reads a list file ("-" = stdin, relative to the current folder): one image per line, relative to the list's folder
// unless absolute; '#' starts a comment, blank lines are ignored, surrounding white space is trimmed. Lines of at most
// 1 MiB are streamed (io::LineReader). Throws IoError naming the list if it cannot be read and FormatError (list and
// line) for a line past the limit or a name that is not a valid image name (core/name.hpp).
std::vector<ImageEntry> read_image_list(const std::string& list_path);

// The images named on the command line, as entries; UsageError for an argument that is not a valid
// image name (core/name.hpp: UTF-8, no tab or line break, at most 4 KiB).
std::vector<ImageEntry> image_arguments(const std::vector<std::string>& images);

}  // namespace vpr::features

namespace vpr::features {
// Sets OpenCV's own worker threads (tools that parallelise across images set 1).
void set_opencv_threads(int threads);

// What the descriptors of this project (BRIEF, FREAK, BinBoost) share.
// The image as a cv::Mat if it is non-empty 8-bit single-channel; UsageError naming `who` otherwise.
cv::Mat checked_gray(cv::InputArray image, const char* who);
// The pixel (cx, cy) of keypoint position `pt` (floor(v + 0.5) per axis) if it is finite and lies at
// least `low` pixels from the left and top borders and `high` from the right and bottom ones of an
// image of `size`; false otherwise (huge coordinates never reach the int conversion).
bool keypoint_pixel(cv::Point2f pt, cv::Size size, int low, int high, int& cx, int& cy);
// Removes the keypoints without such a pixel (keeping the order of the rest) and returns the pixels
// of those kept, pixels[r] for keypoints[r].
std::vector<cv::Point> keep_keypoints_inside(std::vector<cv::KeyPoint>& keypoints, cv::Size size, int low, int high);
// BRIEF's smoothing (Calonder 2010: Gaussian, sigma 2, 9 x 9), separable with integer weights (the
// sampled Gaussian rounded to 1/256 per axis: 7 17 32 46 52 46 32 17 7), accumulated in 32-bit
// integers and never rounded: CV_32S, 65536 times the smoothed intensity, exact and so the same on
// every machine. Pixels closer than kSmoothRadius to a border are 0.
inline constexpr int kSmoothRadius = 4;
cv::Mat smooth_exact(const cv::Mat& gray);
}  // namespace vpr::features

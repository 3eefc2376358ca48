#include <vpr/features/image.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/image/mat.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::features {

namespace fs = std::filesystem;

cv::Mat load_gray(const std::string& path, const image::Limits& limits) {
  cv::Mat gray = image::load_mat(path, image::Mode::gray, limits);
  if (gray.type() != CV_8UC1) throw FormatError(path + ": decoded to an unexpected pixel type");
  return gray;
}

std::vector<ImageEntry> image_arguments(const std::vector<std::string>& images) {
  std::vector<ImageEntry> out;
  for (std::size_t i = 0; i < images.size(); ++i) {
    if (const std::string problem = name_problem(images[i]); !problem.empty())
      throw UsageError("image argument " + std::to_string(i + 1) + " '" + printable(images[i]) + "' " + problem +
                       " (image names are UTF-8 without tabs or line breaks, at most " + std::to_string(kMaxNameBytes) +
                       " bytes)");
    out.push_back({images[i], images[i]});
  }
  return out;
}

std::vector<ImageEntry> read_image_list(const std::string& list_path) {
  const bool from_stdin = io::is_std_stream(list_path);
  std::error_code ec;
  if (!from_stdin && fs::is_directory(list_path, ec))
    throw IoError(list_path + ": is a directory, expected an image list");
  std::unique_ptr<io::ByteSource> src;
  try {
    src = std::make_unique<io::ByteSource>(list_path);
  } catch (const IoError&) {
    throw IoError(list_path + ": cannot open the image list");
  }
  const fs::path base = from_stdin ? fs::path() : fs::path(list_path).parent_path();
  io::LineReader in(*src);  // lines of at most 1 MiB (docs/vpr-extract.md, image lists)
  std::vector<ImageEntry> out;
  std::string line;
  while (in.next(line)) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) continue;
    const auto last = line.find_last_not_of(" \t\r");
    std::string name = line.substr(first, last - first + 1);
    check_name(name, in.where());
    const fs::path p(name);
    out.push_back({name, p.is_absolute() || base.empty() ? name : (base / p).string()});
  }
  return out;
}

}  // namespace vpr::features

namespace vpr::features {
void set_opencv_threads(int threads) { cv::setNumThreads(threads); }

cv::Mat checked_gray(cv::InputArray image, const char* who) {
  if (image.empty()) throw UsageError(std::string(who) + ": the image is empty");
  if (image.type() != CV_8UC1) {
    throw UsageError(std::string(who) + ": the image must be 8-bit single-channel (CV_8UC1), got type " +
                     std::to_string(image.type()) + " with " + std::to_string(image.channels()) + " channel(s)");
  }
  return image.getMat();
}

bool keypoint_pixel(cv::Point2f pt, cv::Size size, int low, int high, int& cx, int& cy) {
  if (!std::isfinite(pt.x) || !std::isfinite(pt.y)) return false;
  const float limit_x = static_cast<float>(size.width - 1 - high);
  const float limit_y = static_cast<float>(size.height - 1 - high);
  // Compare as floats first so that huge coordinates never reach the int conversion.
  if (pt.x < static_cast<float>(low) - 0.5f || pt.y < static_cast<float>(low) - 0.5f || pt.x > limit_x + 0.5f ||
      pt.y > limit_y + 0.5f)
    return false;
  cx = static_cast<int>(std::floor(pt.x + 0.5f));
  cy = static_cast<int>(std::floor(pt.y + 0.5f));
  return cx >= low && cy >= low && cx <= size.width - 1 - high && cy <= size.height - 1 - high;
}

std::vector<cv::Point> keep_keypoints_inside(std::vector<cv::KeyPoint>& keypoints, cv::Size size, int low, int high) {
  std::size_t kept = 0;
  std::vector<cv::Point> pixels;
  pixels.reserve(keypoints.size());
  for (std::size_t i = 0; i < keypoints.size(); ++i) {
    int cx = 0, cy = 0;
    if (!keypoint_pixel(keypoints[i].pt, size, low, high, cx, cy)) continue;
    pixels.emplace_back(cx, cy);
    keypoints[kept++] = keypoints[i];
  }
  keypoints.resize(kept);
  return pixels;
}

namespace {
constexpr std::int32_t kKernel[2 * kSmoothRadius + 1] = {7, 17, 32, 46, 52, 46, 32, 17, 7};
constexpr bool kernel_sums_to_256() {
  std::int32_t sum = 0;
  for (std::int32_t w : kKernel) sum += w;
  return sum == 256;
}
static_assert(kernel_sums_to_256());
}  // namespace

cv::Mat smooth_exact(const cv::Mat& gray) {
  constexpr int kTaps = 2 * kSmoothRadius + 1;
  const int rows = gray.rows;
  const int cols = gray.cols;
  cv::Mat horizontal(rows, cols, CV_32S, cv::Scalar(0));
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* in = gray.ptr<std::uint8_t>(y);
    std::int32_t* out = horizontal.ptr<std::int32_t>(y);
    for (int x = kSmoothRadius; x < cols - kSmoothRadius; ++x) {
      std::int32_t sum = 0;
      for (int t = 0; t < kTaps; ++t) sum += kKernel[t] * static_cast<std::int32_t>(in[x + t - kSmoothRadius]);
      out[x] = sum;
    }
  }
  cv::Mat smoothed(rows, cols, CV_32S, cv::Scalar(0));
  for (int y = kSmoothRadius; y < rows - kSmoothRadius; ++y) {
    std::int32_t* out = smoothed.ptr<std::int32_t>(y);
    for (int t = 0; t < kTaps; ++t) {
      const std::int32_t w = kKernel[t];
      const std::int32_t* in = horizontal.ptr<std::int32_t>(y + t - kSmoothRadius);
      for (int x = kSmoothRadius; x < cols - kSmoothRadius; ++x) out[x] += w * in[x];
    }
  }
  return smoothed;
}

}  // namespace vpr::features

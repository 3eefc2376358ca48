// Implements mat.hpp.
#include <vpr/image/mat.hpp>

#include <vpr/core/error.hpp>

#include "codec_module.hpp"

namespace vpr::image {

static_assert(CV_8U == 0 && CV_16U == 2 && CV_32F == 5 && CV_64F == 6, "Pixels::depth uses OpenCV's depth codes");

namespace {
// The decoder's buffer is the module's cv::Mat (codec_module.hpp): share it, no copy.
cv::Mat as_mat(const Pixels& p) { return *static_cast<const cv::Mat*>(p.owner.get()); }
}  // namespace

cv::Mat decode_mat(std::span<const std::uint8_t> bytes, Mode mode, const std::string& name, const Limits& limits) {
  return as_mat(decode(bytes, mode, name, limits));
}

cv::Mat load_mat(const std::string& path, Mode mode, const Limits& limits) { return as_mat(load(path, mode, limits)); }

std::vector<std::uint8_t> encode_png(const cv::Mat& image) {
  const int depth = image.depth(), channels = image.channels();
  if (image.empty() ||
      !((depth == CV_8U && (channels == 1 || channels == 3 || channels == 4)) || (depth == CV_16U && channels == 1)))
    throw UsageError(
        "encode_png: an 8-bit image of 1, 3 or 4 channels or a 16-bit one of 1 channel is needed, got type " +
        std::to_string(image.type()));
  std::vector<std::uint8_t> out;
  char err[512];
  if (detail::codecs().encode_png(&image, &out, err, sizeof err) != 0)
    throw IoError(std::string("PNG encoding failed: ") + err);
  return out;
}

}  // namespace vpr::image

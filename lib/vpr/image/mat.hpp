// The cv::Mat side of the one image decoder (image.hpp): the same checks and decoder, the result as a
// cv::Mat (sharing the decoder's buffer), and the PNG encoder.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <vpr/image/image.hpp>

namespace vpr::image {

// decode() / load() of image.hpp, as a cv::Mat.
cv::Mat decode_mat(std::span<const std::uint8_t> bytes, Mode mode, const std::string& name, const Limits& limits = {});
cv::Mat load_mat(const std::string& path, Mode mode, const Limits& limits = {});

// A PNG of an 8-bit image of 1, 3 (BGR) or 4 channels, or a 16-bit one of 1 channel. Throws
// UsageError for another type and IoError if encoding fails or the codec module cannot be loaded.
std::vector<std::uint8_t> encode_png(const cv::Mat& image);

}  // namespace vpr::image

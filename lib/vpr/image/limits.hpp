// The caps of the one image decoder (image.hpp), apart so that headers without OpenCV can carry them.
#pragma once

#include <cstdint>

namespace vpr::image {

// Default cap on decoded pixels (width * height): 100 megapixels.
inline constexpr std::uint64_t kDefaultMaxPixels = 100'000'000;
// Default cap on the bytes of one image or map file: 512 MiB (an uncompressed 100-megapixel 16-bit
// RGB image is 600 MB: such files need a larger cap through the API).
inline constexpr std::uint64_t kDefaultMaxBytes = 512ull << 20;

struct Limits {
  std::uint64_t max_pixels = kDefaultMaxPixels;  // 0 = no cap (and formats without a header parser allowed)
  std::uint64_t max_bytes = kDefaultMaxBytes;    // 0 = no cap
};

}  // namespace vpr::image

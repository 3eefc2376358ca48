// Fuzz target 'image': the one image decoder (lib/vpr/image/image.hpp), what every image, label map
// and depth map the tools read goes through: the header parsers of PNG, JPEG, PNM, BMP, TIFF and
// WebP, the pixel cap, the damage checks (PNG chunks and their CRCs; JPEG marker segments, entropy-
// coded data and libjpeg's check decode) and OpenCV's decoders behind them. The first byte picks the
// mode (gray, color, unchanged); the rest is the file.
//
// An image the decoder accepts must be one of the formats with a header parser (the cap is set, so
// no other format may pass), have the header's size (or the transposed one: a JPEG's or TIFF's
// orientation tag turns it), stay within the cap, have the mode's channels, and its 8-bit grey
// pixels must come back unchanged from the PNG encoder and the decoder.
#include "fuzz_target.hpp"

#include <string>

#include <opencv2/core.hpp>

#include <vpr/image/image.hpp>
#include <vpr/image/mat.hpp>

namespace {

namespace vi = vpr::image;

// Well above the 64 KiB inputs' honest images (a PNG of 64 KiB can hold a few megapixels of one
// colour) and small enough that a decode stays far below the target's 512 MiB allocation limit.
constexpr std::uint64_t kMaxPixels = std::uint64_t{1} << 22;

}  // namespace

VPR_FUZZ_TARGET(image) {
  if (data.empty()) return;
  const vi::Mode mode = data[0] % 3 == 0 ? vi::Mode::gray : data[0] % 3 == 1 ? vi::Mode::color : vi::Mode::unchanged;
  const vpr::fuzz::Bytes file = data.subspan(1);
  vi::Limits limits;
  limits.max_pixels = kMaxPixels;
  const std::string name = "fuzz-input";
  const cv::Mat image = vi::decode_mat(file, mode, name, limits);

  const auto header = vi::read_header(file, name);
  vpr::fuzz::check(header.has_value(), "target image: decoded a file without a header parser under a pixel cap");
  const auto w = static_cast<std::uint64_t>(image.cols), h = static_cast<std::uint64_t>(image.rows);
  vpr::fuzz::check(w > 0 && h > 0, "target image: an accepted image of no pixels");
  vpr::fuzz::check((w == header->width && h == header->height) || (w == header->height && h == header->width),
                   "target image: decoded " + std::to_string(w) + " x " + std::to_string(h) + ", the " +
                       vi::format_name(header->format) + " header says " + std::to_string(header->width) + " x " +
                       std::to_string(header->height));
  vpr::fuzz::check(w * h <= kMaxPixels, "target image: decoded past the pixel cap");
  if (mode == vi::Mode::gray) vpr::fuzz::check(image.type() == CV_8UC1, "target image: gray mode gave another type");
  if (mode == vi::Mode::color) vpr::fuzz::check(image.type() == CV_8UC3, "target image: color mode gave another type");
  if (image.depth() != CV_8U || image.channels() != 1) return;
  try {
    const cv::Mat back = vi::decode_mat(vi::encode_png(image), vi::Mode::unchanged, "round trip", limits);
    vpr::fuzz::check(back.type() == CV_8UC1 && back.size() == image.size() && cv::norm(back, image, cv::NORM_INF) == 0,
                     "target image: the PNG round trip changed the pixels");
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target image: an image the decoder accepted does not round-trip: ") + e.what());
  }
}

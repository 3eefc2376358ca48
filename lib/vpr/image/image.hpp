// The one image decoder of vpr-cues: every image and map the tools read (gray images for the
// extractors, colour images for vpr-segment, 8/16-bit label and depth maps for the cues) and every
// PNG they write (vpr-segment's label maps, vpr-evaluate's plots) goes through this module.
//
// Design (docs/reliability.md, "Images"):
// - Bounded read: a file is read once, whole, with a byte cap (kDefaultMaxBytes); a regular file
//   larger than the cap fails before a byte is read, a pipe or device fails once it passes the cap,
//   and an input whose first bytes are no image format this module knows fails after those bytes
//   (so /dev/zero fails at once).
// - Pixel cap: the width and height are parsed from the header here (PNG IHDR, JPEG SOFn, PNM P1-P6,
//   BMP, TIFF first IFD, WebP VP8/VP8L/VP8X) and width * height is checked against the cap before
//   anything is decoded (for a TIFF also the strip or tile its decoder buffers). The parsers read
//   the sizes as OpenCV's decoders do, and a format is recognised only by the signature OpenCV's
//   decoder for it claims a file by, so the decoder that runs is the one whose header was checked
//   (tests/fuzz/README.md, findings 9-12). Other formats OpenCV could read (OpenEXR, JPEG 2000,
//   Radiance HDR, PFM, PAM, Sun raster, ...) have no header parser here, so they are refused while a
//   cap is set; with the cap 0 (no cap) they are handed to OpenCV unchecked.
// - Damage check: a damaged image is an unreadable image. PNG chunks are walked to IEND with their
//   CRCs; JPEG marker segments and entropy-coded data are walked to EOI and the image is then
//   decoded once by libjpeg (grey, 1/8 scale: every component's entropy-coded data, where the
//   warnings come from) with an error manager of ours that turns every warning ("Corrupt JPEG
//   data", "Premature end of JPEG file") into a FormatError, so nothing of libjpeg's reaches stderr
//   when OpenCV decodes it after. The cost: about one more entropy decoding (measured +2.5-3.5 ms
//   on a 640 x 480 photo whose decode takes 3 ms, +0.08 ms on a 160 x 120 one); binary PNM and uncompressed BMP must
//   hold all their pixel bytes; WebP its RIFF size.
// - Codecs on demand: the OpenCV imgcodecs calls live in a loadable module of ours
//   (libvpr_imgcodecs.so, codec_module.hpp) opened with dlopen on the first decode or encode
//   (module.hpp says where it is looked for; $VPR_IMGCODECS overrides), so a tool that never touches
//   an image does not load imgcodecs' ~140 shared libraries. This header has no OpenCV in it either:
//   a decoded image is a Pixels, and mat.hpp gives the cv::Mat view for the modules that use
//   OpenCV anyway (features, segment); a tool that links only this part (vpr-augment, through the
//   cues' maps) does not load OpenCV at all until it reads a map.
// - Thread safety: OpenCV builds its codec table on first use behind a function-local static that
//   ThreadSanitizer cannot see; the module is opened and one tiny PNG round trip is made under a
//   static of ours, before the first decode or encode of the process, whichever thread makes it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include <vpr/image/limits.hpp>

namespace vpr::image {

enum class Mode {
  gray,       // 8-bit, one channel (colour converted by the decoder)
  color,      // 8-bit BGR, three channels
  unchanged,  // as stored: 16-bit PNG and float TIFF keep their values, alpha is kept
};

enum class Format { png, jpeg, pnm, bmp, tiff, webp };
const char* format_name(Format f);

struct Header {
  Format format;
  std::uint64_t width = 0, height = 0;
  // TIFF: the pixels of one strip or tile, which OpenCV's decoder buffers at once (as 32-bit RGBA)
  // and sizes from the file's RowsPerStrip or TileWidth x TileLength, not from the image's size;
  // check() holds it to the pixel cap too. 0 for the other formats.
  std::uint64_t block_pixels = 0;
};

// The format of `bytes` by its magic, or nothing if it is none of Format.
std::optional<Format> sniff(std::span<const std::uint8_t> bytes);
// The format and size from the header; nothing if the format is not one of Format. Throws
// TruncatedError or FormatError naming `name` for a known format whose header is cut or invalid.
std::optional<Header> read_header(std::span<const std::uint8_t> bytes, const std::string& name);
// Throws TruncatedError/FormatError naming `name` if the file's structure is damaged (see above).
void check_intact(std::span<const std::uint8_t> bytes, const Header& header, const std::string& name);

// The whole file at `path` (not "-"), at most `max_bytes` (0 = no cap). With `require_image`, an
// input whose first bytes are no known format fails after reading them. Throws IoError for a file
// that cannot be opened or read (or a folder) and FormatError past the cap, naming the file (and
// `what` it is, if given: "FILE: cannot open model: ...").
std::vector<std::uint8_t> read_file(const std::string& path, std::uint64_t max_bytes, bool require_image,
                                    const std::string& what = "");

// A decoded image: `height` rows of `step` bytes at `data`, each `width` pixels of `channels`
// samples of `depth` (OpenCV's depth code: 0 8-bit, 2 16-bit, 5 32-bit float, 6 64-bit float, ...).
// Kept alive by `owner` (the decoder's buffer).
struct Pixels {
  std::uint32_t width = 0, height = 0;
  int channels = 0, depth = 0;
  std::size_t step = 0;
  const std::uint8_t* data = nullptr;
  std::shared_ptr<void> owner;
};

// Checks `bytes` (the content of the file `name`) before decoding: the header, the pixel cap and
// the damage check. Throws FormatError naming `name`: unknown format (while a pixel cap is set),
// too many pixels (with both sizes and the cap), damaged data; IoError if the codec module cannot
// be loaded (the JPEG check runs libjpeg in it).
void check(std::span<const std::uint8_t> bytes, const std::string& name, const Limits& limits);
// check + decode. Throws as check does, and FormatError for data the decoder refuses.
Pixels decode(std::span<const std::uint8_t> bytes, Mode mode, const std::string& name, const Limits& limits = {});
// read_file + decode.
Pixels load(const std::string& path, Mode mode, const Limits& limits = {});

}  // namespace vpr::image

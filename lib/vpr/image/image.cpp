// Implements image.hpp (the design note is there).
#include <vpr/image/image.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <limits>
#include <string_view>

#include <vpr/core/error.hpp>
#include <vpr/core/number.hpp>
#include <vpr/image/module.hpp>

#include "codec_module.hpp"

namespace vpr::image {

namespace {

using Bytes = std::span<const std::uint8_t>;

std::uint32_t be16(Bytes b, std::size_t at) { return std::uint32_t{b[at]} << 8 | b[at + 1]; }
std::uint32_t be32(Bytes b, std::size_t at) { return be16(b, at) << 16 | be16(b, at + 2); }
std::uint32_t le16(Bytes b, std::size_t at) { return std::uint32_t{b[at + 1]} << 8 | b[at]; }
std::uint32_t le32(Bytes b, std::size_t at) { return le16(b, at + 2) << 16 | le16(b, at); }
std::uint32_t le24(Bytes b, std::size_t at) { return std::uint32_t{b[at + 2]} << 16 | le16(b, at); }

bool starts_with(Bytes b, std::string_view magic) {
  return b.size() >= magic.size() && std::memcmp(b.data(), magic.data(), magic.size()) == 0;
}

[[noreturn]] void truncated(const std::string& name, Format f, const std::string& what) {
  throw TruncatedError(name + ": damaged " + format_name(f) + " image: truncated: " + what);
}
[[noreturn]] void damaged(const std::string& name, Format f, const std::string& what) {
  throw FormatError(name + ": damaged " + format_name(f) + " image: " + what);
}
void need(Bytes b, std::size_t n, const std::string& name, Format f, const char* what) {
  if (b.size() < n) truncated(name, f, std::string("the file ends inside the ") + what);
}

// --- headers ---------------------------------------------------------------------------------------

bool is_jpeg_sof(std::uint8_t m) {
  // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC).
  return m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
}
bool jpeg_marker_has_length(std::uint8_t m) { return !(m == 0x01 || (m >= 0xD0 && m <= 0xD9)); }

Header png_header(Bytes b, const std::string& name) {
  need(b, 33, name, Format::png, "IHDR chunk");
  if (be32(b, 8) != 13 || std::memcmp(b.data() + 12, "IHDR", 4) != 0)
    damaged(name, Format::png, "the first chunk is not a 13-byte IHDR");
  return {Format::png, be32(b, 16), be32(b, 20)};
}

Header jpeg_header(Bytes b, const std::string& name) {
  std::size_t at = 2;
  for (;;) {
    need(b, at + 2, name, Format::jpeg, "marker segments before the frame header (SOFn)");
    if (b[at] != 0xFF) damaged(name, Format::jpeg, "no marker at offset " + std::to_string(at));
    const std::uint8_t m = b[at + 1];
    if (m == 0xFF) {  // fill byte
      ++at;
      continue;
    }
    if (m == 0xDA || m == 0xD9) damaged(name, Format::jpeg, "no frame header (SOFn) before the scan");
    if (!jpeg_marker_has_length(m)) {
      at += 2;
      continue;
    }
    need(b, at + 4, name, Format::jpeg, "a marker segment's length");
    const std::size_t length = be16(b, at + 2);
    if (length < 2) damaged(name, Format::jpeg, "segment length below 2 at offset " + std::to_string(at));
    if (is_jpeg_sof(m)) {
      need(b, at + 9, name, Format::jpeg, "frame header (SOFn)");
      const std::uint32_t height = be16(b, at + 5), width = be16(b, at + 7);
      if (height == 0) damaged(name, Format::jpeg, "the frame header gives height 0 (a DNL height is not supported)");
      return {Format::jpeg, width, height};
    }
    at += 2 + length;
  }
}

// White space as PNM and OpenCV's PNM decoder take it (space, tab, CR, LF, VT, FF).
bool pnm_space(std::uint8_t c) { return c != 0 && std::strchr(" \t\r\n\v\f", c) != nullptr; }

// PNM: "P1".."P6", then width, height and (except P1, P4) maxval, separated by white space with
// '#' comments to the end of a line; one white-space byte before the data of the binary kinds.
struct PnmHeader {
  Header header;
  std::uint32_t maxval = 1;
  std::size_t data_offset = 0;
};
PnmHeader pnm_header(Bytes b, const std::string& name) {
  const int kind = b[1] - '0';
  const int fields = kind == 1 || kind == 4 ? 2 : 3;
  std::size_t at = 2;
  std::uint64_t values[3] = {0, 0, 1};
  for (int i = 0; i < fields; ++i) {
    for (;;) {
      if (at >= b.size()) truncated(name, Format::pnm, "the file ends inside the header");
      if (b[at] == '#') {
        while (at < b.size() && b[at] != '\n' && b[at] != '\r') ++at;
      } else if (pnm_space(b[at])) {
        ++at;
      } else {
        break;
      }
    }
    const std::size_t start = at;
    while (at < b.size() && b[at] >= '0' && b[at] <= '9') ++at;
    if (at == b.size()) truncated(name, Format::pnm, "the file ends inside the header");
    const std::string_view text(reinterpret_cast<const char*>(b.data()) + start, at - start);
    const auto value = parse_number<std::uint64_t>(text);
    static const char* const kField[3] = {"width", "height", "maxval"};
    if (!value)
      damaged(name, Format::pnm,
              std::string("the header's ") + kField[i] + " '" + std::string(text) + "' " +
                  (text.empty() ? "is missing" : number_problem<std::uint64_t>(text)));
    values[i] = *value;
    // OpenCV's decoder takes the byte after a number as its end, whatever it is (a '#' there starts
    // no comment): so does this parser, so that both read the same sizes.
    if (i + 1 < fields) ++at;
  }
  if (fields == 3 && (values[2] == 0 || values[2] > 65535))
    damaged(name, Format::pnm, "maxval " + std::to_string(values[2]) + " is not in 1..65535");
  return {{Format::pnm, values[0], values[1]}, static_cast<std::uint32_t>(values[2]), at + 1};
}

Header bmp_header(Bytes b, const std::string& name) {
  need(b, 26, name, Format::bmp, "header");
  const std::uint32_t dib = le32(b, 14);
  if (dib == 12) return {Format::bmp, le16(b, 18), le16(b, 20)};
  if (dib < 40) damaged(name, Format::bmp, "unknown DIB header size " + std::to_string(dib));
  const auto width = static_cast<std::int32_t>(le32(b, 18));
  const auto height = static_cast<std::int32_t>(le32(b, 22));  // negative: rows top-down
  if (width < 0) damaged(name, Format::bmp, "negative width " + std::to_string(width));
  const std::int64_t h = height < 0 ? -std::int64_t{height} : height;
  return {Format::bmp, static_cast<std::uint64_t>(width), static_cast<std::uint64_t>(h)};
}

Header tiff_header(Bytes b, const std::string& name) {
  need(b, 8, name, Format::tiff, "header");
  const bool le = b[0] == 'I';
  const auto u16 = [&](std::size_t at) { return le ? le16(b, at) : be16(b, at); };
  const auto u32 = [&](std::size_t at) { return le ? le32(b, at) : be32(b, at); };
  if (u16(2) == 43) damaged(name, Format::tiff, "BigTIFF is not supported");
  const std::size_t ifd = u32(4);
  if (ifd < 8) damaged(name, Format::tiff, "first IFD offset " + std::to_string(ifd) + " points into the header");
  if (ifd > b.size() || b.size() - ifd < 2)
    truncated(name, Format::tiff, "the first IFD lies past the end of the file");
  const std::size_t entries = u16(ifd);
  if ((b.size() - ifd - 2) / 12 < entries) truncated(name, Format::tiff, "the file ends inside the first IFD");
  // The pixel cap holds only if these are the sizes the decoder uses: an entry libtiff would read
  // otherwise (a second ImageWidth, which it ignores; a count other than 1) makes the file damaged.
  // The same for the fields that size the decoder's strip or tile buffer.
  std::optional<std::uint64_t> width, height, rows_per_strip, tile_width, tile_length;
  const struct {
    std::uint32_t tag;
    const char* field;
    std::optional<std::uint64_t>* value;
  } fields[] = {{256, "ImageWidth", &width},
                 {257, "ImageLength", &height},
                 {278, "RowsPerStrip", &rows_per_strip},
                 {322, "TileWidth", &tile_width},
                 {323, "TileLength", &tile_length}};
  for (std::size_t i = 0; i < entries; ++i) {
    const std::size_t e = ifd + 2 + 12 * i;
    const std::uint32_t tag = u16(e), type = u16(e + 2);
    const auto f = std::find_if(std::begin(fields), std::end(fields), [&](const auto& k) { return k.tag == tag; });
    if (f == std::end(fields)) continue;
    const std::string field = f->field;
    if (f->value->has_value()) damaged(name, Format::tiff, "the first IFD has " + field + " twice");
    if (const std::uint32_t count = u32(e + 4); count != 1)
      damaged(name, Format::tiff, field + " has " + std::to_string(count) + " values (1 expected)");
    if (type == 3)
      *f->value = u16(e + 8);  // SHORT, left-justified in the value field
    else if (type == 4)
      *f->value = u32(e + 8);  // LONG
    else
      damaged(name, Format::tiff, field + " has type " + std::to_string(type) + " (SHORT or LONG expected)");
  }
  if (!width || !height) damaged(name, Format::tiff, "the first IFD has no ImageWidth or ImageLength");
  Header h{Format::tiff, *width, *height};
  // As the decoder sizes its buffer: a tile, or a strip of RowsPerStrip rows of the image's width
  // (0 and 2^32 - 1, "one strip", are the image's height).
  if (tile_width || tile_length) {
    h.block_pixels = tile_width.value_or(0) * tile_length.value_or(0);
  } else {
    const std::uint64_t rows = rows_per_strip.value_or(0);
    h.block_pixels = *width * (rows == 0 || rows == 0xFFFFFFFF ? *height : rows);
  }
  return h;
}

Header webp_header(Bytes b, const std::string& name) {
  need(b, 32, name, Format::webp, "first chunk");  // OpenCV's WebP decoder claims files of 32 bytes and more
  if (std::memcmp(b.data() + 12, "VP8 ", 4) == 0) {
    if (b[23] != 0x9D || b[24] != 0x01 || b[25] != 0x2A) damaged(name, Format::webp, "no VP8 start code");
    return {Format::webp, le16(b, 26) & 0x3FFF, le16(b, 28) & 0x3FFF};
  }
  if (std::memcmp(b.data() + 12, "VP8L", 4) == 0) {
    if (b[20] != 0x2F) damaged(name, Format::webp, "no VP8L signature");
    const std::uint32_t bits = le32(b, 21);
    return {Format::webp, (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1};
  }
  if (std::memcmp(b.data() + 12, "VP8X", 4) == 0)
    return {Format::webp, std::uint64_t{le24(b, 24)} + 1, std::uint64_t{le24(b, 27)} + 1};
  damaged(name, Format::webp, "the first chunk is none of VP8, VP8L, VP8X");
}

// --- damage checks ---------------------------------------------------------------------------------

void check_png(Bytes b, const std::string& name) {
  std::size_t at = 8;
  for (;;) {
    if (b.size() - at < 12)
      truncated(name, Format::png, "the file ends at offset " + std::to_string(b.size()) + " before the IEND chunk");
    const std::uint32_t length = be32(b, at);
    const std::string type(reinterpret_cast<const char*>(b.data()) + at + 4, 4);
    if (length > 0x7FFFFFFFu || length > b.size() - at - 12)
      truncated(name, Format::png,
                "chunk " + type + " at offset " + std::to_string(at) + " runs past the end of the file");
    const auto crc = static_cast<std::uint32_t>(crc32(crc32(0L, Z_NULL, 0), b.data() + at + 4, length + 4));
    if (crc != be32(b, at + 8 + length))
      damaged(name, Format::png, "chunk " + type + " at offset " + std::to_string(at) + " fails its CRC");
    if (type == "IEND") return;
    at += 12 + std::size_t{length};
  }
}

// Walks the marker segments and the entropy-coded data that follows each SOS, to EOI.
void walk_jpeg(Bytes b, const std::string& name) {
  std::size_t at = 2;
  for (;;) {
    if (at + 2 > b.size())
      truncated(name, Format::jpeg, "the file ends at offset " + std::to_string(b.size()) + " before EOI");
    if (b[at] != 0xFF) damaged(name, Format::jpeg, "no marker at offset " + std::to_string(at));
    const std::uint8_t m = b[at + 1];
    if (m == 0xFF) {
      ++at;
      continue;
    }
    if (m == 0xD9) return;  // EOI
    if (!jpeg_marker_has_length(m)) {
      at += 2;
      continue;
    }
    if (at + 4 > b.size()) truncated(name, Format::jpeg, "the file ends inside a marker segment");
    const std::size_t length = be16(b, at + 2);
    if (length < 2) damaged(name, Format::jpeg, "segment length below 2 at offset " + std::to_string(at));
    if (at + 2 + length > b.size())
      truncated(name, Format::jpeg, "the segment at offset " + std::to_string(at) + " runs past the end of the file");
    at += 2 + length;
    if (m != 0xDA) continue;
    // Entropy-coded data: up to the next marker that is not a stuffed 0xFF00, a restart marker or fill.
    for (;;) {
      const void* ff = std::memchr(b.data() + at, 0xFF, b.size() - at);
      if (!ff) truncated(name, Format::jpeg, "the entropy-coded data runs to the end of the file (no EOI)");
      at = static_cast<std::size_t>(static_cast<const std::uint8_t*>(ff) - b.data());
      std::size_t next = at + 1;
      while (next < b.size() && b[next] == 0xFF) ++next;
      if (next == b.size())
        truncated(name, Format::jpeg, "the entropy-coded data runs to the end of the file (no EOI)");
      if (b[next] == 0x00 || (b[next] >= 0xD0 && b[next] <= 0xD7)) {
        at = next + 1;
        continue;
      }
      at = next - 1;
      break;
    }
  }
}

// Bytes a binary PNM or an uncompressed BMP must hold; nothing for the others.
void check_pixel_bytes(Bytes b, const std::string& name, Format f, std::uint64_t offset, std::uint64_t row_bytes,
                       std::uint64_t rows) {
  if (offset > b.size() || (b.size() - offset) / (row_bytes == 0 ? 1 : row_bytes) < rows)
    truncated(name, f,
              std::to_string(b.size()) + " bytes, fewer than the " + std::to_string(offset + row_bytes * rows) +
                  " its header calls for");
}

// --- the codec module ------------------------------------------------------------------------------

}  // namespace

namespace detail {
const VprCodecs& codecs() {
  static const VprCodecs& c = []() -> const VprCodecs& {
    const auto entry = reinterpret_cast<VprCodecsEntry>(module_symbol(VPR_CODECS_FILE, "vpr_codecs", "VPR_IMGCODECS"));
    const VprCodecs* m = entry();
    if (!m || m->abi != VPR_CODECS_ABI)
      throw IoError(std::string(VPR_CODECS_FILE) + ": not the image codecs module of this build of vpr (ABI " +
                    std::to_string(m ? m->abi : -1) + ", expected " + std::to_string(VPR_CODECS_ABI) + ")");
    char err[256];
    if (m->warm_up(err, sizeof err) != 0) throw IoError(std::string(VPR_CODECS_FILE) + ": " + err);
    return *m;
  }();
  return c;
}
}  // namespace detail

using detail::codecs;

const char* format_name(Format f) {
  switch (f) {
    case Format::png:
      return "PNG";
    case Format::jpeg:
      return "JPEG";
    case Format::pnm:
      return "PNM";
    case Format::bmp:
      return "BMP";
    case Format::tiff:
      return "TIFF";
    case Format::webp:
      return "WebP";
  }
  return "?";
}

std::optional<Format> sniff(Bytes b) {
  if (starts_with(b, "\x89PNG\r\n\x1a\n")) return Format::png;
  if (starts_with(b, "\xFF\xD8\xFF")) return Format::jpeg;
  // Each rule at least as strict as the signature OpenCV's decoder of that format claims a file by,
  // so that the decoder OpenCV picks is the one whose header was checked here ("P44" is no PNM to
  // OpenCV, whose PNM decoder wants white space after the digit: it hands the file on to the
  // DICOM decoder, which aborts on a malformed file).
  if (b.size() >= 3 && b[0] == 'P' && b[1] >= '1' && b[1] <= '6' && pnm_space(b[2]))
    return Format::pnm;
  if (starts_with(b, "BM")) return Format::bmp;
  if (starts_with(b, std::string_view("II*\0", 4)) || starts_with(b, std::string_view("MM\0*", 4)) ||
      starts_with(b, std::string_view("II+\0", 4)) || starts_with(b, std::string_view("MM\0+", 4)))
    return Format::tiff;
  if (b.size() >= 15 && starts_with(b, "RIFF") && std::memcmp(b.data() + 8, "WEBPVP8", 7) == 0) return Format::webp;
  return std::nullopt;
}

std::optional<Header> read_header(Bytes b, const std::string& name) {
  const auto f = sniff(b);
  if (!f) return std::nullopt;
  switch (*f) {
    case Format::png:
      return png_header(b, name);
    case Format::jpeg:
      return jpeg_header(b, name);
    case Format::pnm:
      return pnm_header(b, name).header;
    case Format::bmp:
      return bmp_header(b, name);
    case Format::tiff:
      return tiff_header(b, name);
    case Format::webp:
      return webp_header(b, name);
  }
  return std::nullopt;
}

// The pixel values of an ASCII PNM (P1-P3) from `at` (past the one separator after the header, as
// OpenCV's decoder reads them): decimal numbers (P1: single digits, which may touch) between white
// space and '#' comments, at least `values` of them, a P2/P3 number not running into the end of the
// file; anything else is damage (OpenCV's decoder would fail on it, after printing its own message).
void check_ascii_pnm(Bytes b, const std::string& name, std::size_t at, std::uint64_t values, bool bits) {
  std::uint64_t seen = 0;
  while (seen < values) {
    if (at >= b.size())
      truncated(name, Format::pnm,
                "the pixel values end after " + std::to_string(seen) + " of " + std::to_string(values));
    const std::uint8_t c = b[at];
    if (c == '#') {
      while (at < b.size() && b[at] != '\n' && b[at] != '\r') ++at;
    } else if (pnm_space(c)) {
      ++at;
    } else if (c >= '0' && c <= '9') {
      ++seen;
      ++at;
      if (!bits) {
        while (at < b.size() && b[at] >= '0' && b[at] <= '9') ++at;
        if (at == b.size()) truncated(name, Format::pnm, "the last pixel value runs into the end of the file");
        ++at;  // the byte that ends a number is the decoder's, as in the header
      }
    } else {
      damaged(name, Format::pnm,
              "byte " + std::to_string(c) + " at offset " + std::to_string(at) + " among the pixel values (digits expected)");
    }
  }
}

void check_intact(Bytes b, const Header& h, const std::string& name) {
  switch (h.format) {
    case Format::png:
      check_png(b, name);
      return;
    case Format::jpeg: {
      walk_jpeg(b, name);
      char err[256];
      if (codecs().check_jpeg(b.data(), b.size(), err, sizeof err) != 0) damaged(name, Format::jpeg, err);
      return;
    }
    case Format::pnm: {
      const int kind = b[1] - '0';
      const PnmHeader p = pnm_header(b, name);
      if (kind < 4) {
        check_ascii_pnm(b, name, p.data_offset, h.width * h.height * (kind == 3 ? 3 : 1), kind == 1);
        return;
      }
      const std::uint64_t channels = kind == 6 ? 3 : 1, sample = p.maxval > 255 ? 2 : 1;
      const std::uint64_t row = kind == 4 ? (h.width + 7) / 8 : h.width * channels * sample;
      check_pixel_bytes(b, name, Format::pnm, p.data_offset, row, h.height);
      return;
    }
    case Format::bmp: {
      if (le32(b, 14) < 40 || b.size() < 34) return;
      const std::uint32_t bpp = le16(b, 28), compression = le32(b, 30);
      if (compression > 3)
        damaged(name, Format::bmp, "compression " + std::to_string(compression) + " (0-3 are read: none, RLE8, RLE4, bit fields)");
      if (compression != 0) return;  // RLE and bit fields: the decoder checks them
      check_pixel_bytes(b, name, Format::bmp, le32(b, 10), (h.width * bpp + 31) / 32 * 4, h.height);
      return;
    }
    case Format::webp: {
      const std::uint64_t riff = le32(b, 4);
      if (riff + 8 > b.size())
        truncated(name, Format::webp,
                  std::to_string(b.size()) + " bytes, fewer than the " + std::to_string(riff + 8) +
                      " its RIFF header calls for");
      return;
    }
    case Format::tiff:
      return;  // strips and tiles: the decoder checks their offsets
  }
}

std::vector<std::uint8_t> read_file(const std::string& path, std::uint64_t max_bytes, bool require_image,
                                    const std::string& what) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(path + ": cannot open" + (what.empty() ? "" : " " + what) + ": " + std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw IoError(path + ": cannot stat: " + std::strerror(errno));
  if (S_ISDIR(st.st_mode)) throw IoError(path + ": is a directory");
  const std::string cap_text = std::to_string(max_bytes) + " bytes, the cap for one image or map file";
  if (S_ISREG(st.st_mode) && max_bytes != 0 && static_cast<std::uint64_t>(st.st_size) > max_bytes)
    throw FormatError(path + ": " + std::to_string(st.st_size) + " bytes is more than " + cap_text);
  std::vector<std::uint8_t> bytes;
  if (S_ISREG(st.st_mode) && st.st_size > 0) bytes.reserve(static_cast<std::size_t>(st.st_size));
  constexpr std::size_t kChunk = 1 << 16;
  bool sniffed = !require_image;
  for (;;) {
    const std::size_t old = bytes.size();
    bytes.resize(old + kChunk);
    const ssize_t got = ::read(fd, bytes.data() + old, kChunk);
    if (got < 0 && errno == EINTR) {
      bytes.resize(old);
      continue;
    }
    if (got < 0) throw IoError(path + ": read failed: " + std::strerror(errno));
    bytes.resize(old + static_cast<std::size_t>(got));
    if (max_bytes != 0 && bytes.size() > max_bytes)
      throw FormatError(path + ": more than " + cap_text + " (not a regular file: stopped reading there)");
    if (!sniffed && (bytes.size() >= 16 || got == 0)) {
      if (!bytes.empty() && !sniff(bytes))
        throw FormatError(path + ": not a readable image: not of a format read here (PNG, JPEG, PNM, BMP, TIFF, WebP)");
      sniffed = true;
    }
    if (got == 0) break;
  }
  return bytes;
}

void check(Bytes bytes, const std::string& name, const Limits& limits) {
  if (bytes.empty()) throw FormatError(name + ": not a readable image: the file is empty");
  const auto header = read_header(bytes, name);
  if (!header) {
    if (limits.max_pixels == 0) return;
    throw FormatError(name +
                      ": not a readable image: not of a format whose size can be checked before decoding "
                      "(PNG, JPEG, PNM, BMP, TIFF, WebP); --max-pixels 0 lets OpenCV try any format it reads");
  }
  if (header->width == 0 || header->height == 0)
    throw FormatError(name + ": " + format_name(header->format) + " header gives an empty image (" +
                      std::to_string(header->width) + " x " + std::to_string(header->height) + ")");
  const std::uint64_t pixels = header->width * header->height;  // each below 2^32: no overflow
  if (limits.max_pixels != 0 && pixels > limits.max_pixels)
    throw FormatError(name + ": " + std::to_string(header->width) + " x " + std::to_string(header->height) +
                      " pixels (" + std::to_string(pixels) + ") is more than the cap of " +
                      std::to_string(limits.max_pixels) + " pixels (--max-pixels)");
  if (limits.max_pixels != 0 && header->block_pixels > limits.max_pixels)
    throw FormatError(name + ": a TIFF strip or tile of " + std::to_string(header->block_pixels) +
                      " pixels (RowsPerStrip or TileWidth x TileLength) is more than the cap of " +
                      std::to_string(limits.max_pixels) + " pixels (--max-pixels): the decoder buffers one whole");
  check_intact(bytes, *header, name);
}

Pixels decode(Bytes bytes, Mode mode, const std::string& name, const Limits& limits) {
  check(bytes, name, limits);
  if (bytes.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw FormatError(name + ": too large for OpenCV's decoder (2 GiB or more)");
  const int flags = mode == Mode::gray    ? VPR_DECODE_GRAY
                    : mode == Mode::color ? VPR_DECODE_COLOR
                                          : VPR_DECODE_UNCHANGED;
  const VprCodecs& c = codecs();
  VprDecoded d{};
  char err[512];
  if (c.decode(bytes.data(), bytes.size(), flags, &d, err, sizeof err) != 0)
    throw FormatError(name + ": not a readable image: " + err);
  Pixels p;
  p.owner = std::shared_ptr<void>(d.handle, c.release);
  const auto w = static_cast<std::uint64_t>(d.width), h = static_cast<std::uint64_t>(d.height);
  if (limits.max_pixels != 0 && w * h > limits.max_pixels)
    throw FormatError(name + ": " + std::to_string(w) + " x " + std::to_string(h) + " pixels is more than the cap of " +
                      std::to_string(limits.max_pixels) + " pixels (--max-pixels)");
  p.width = static_cast<std::uint32_t>(w);
  p.height = static_cast<std::uint32_t>(h);
  p.channels = d.channels;
  p.depth = d.depth;
  p.step = d.step;
  p.data = d.data;
  return p;
}

Pixels load(const std::string& path, Mode mode, const Limits& limits) {
  const auto bytes = read_file(path, limits.max_bytes, limits.max_pixels != 0);
  return decode(bytes, mode, path, limits);
}

}  // namespace vpr::image

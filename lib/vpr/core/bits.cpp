#include <vpr/core/bits.hpp>

#include <bit>
#include <cstring>

#include <vpr/core/error.hpp>

namespace vpr {

namespace {

// Mask of the valid bits in the last word of a `bits`-wide string (all ones if it is full).
std::uint64_t last_word_mask(std::size_t bits) {
  const std::size_t rem = bits % 64;
  return rem == 0 ? ~std::uint64_t{0} : (std::uint64_t{1} << rem) - 1;
}

// Mask of the valid bits in the last byte of a `bits`-wide string.
std::uint8_t last_byte_mask(std::size_t bits) {
  const std::size_t rem = bits % 8;
  return rem == 0 ? std::uint8_t{0xFF} : static_cast<std::uint8_t>((1U << rem) - 1U);
}

// Little-endian byte order of words on this (x86_64, aarch64) target: a row's bytes in file order are
// exactly the row's words in memory, so copies are plain memcpy.
static_assert(std::endian::native == std::endian::little, "vpr-cues assumes a little-endian host");

}  // namespace

void BitMatrix::push_back_bytes(std::span<const std::uint8_t> bytes) {
  const std::size_t nbytes = row_bytes();
  if (bytes.size() != nbytes)
    throw FormatError("bit string has " + std::to_string(bytes.size()) + " bytes, expected " + std::to_string(nbytes));
  if (nbytes > 0 && (bytes[nbytes - 1] & ~last_byte_mask(bits_)) != 0)
    throw FormatError("padding bits past bit " + std::to_string(bits_) + " are set");
  resize(rows_ + 1);
  std::memcpy(row(rows_ - 1), bytes.data(), nbytes);
}

void BitMatrix::copy_row_bytes(std::size_t r, std::uint8_t* out) const { std::memcpy(out, row(r), row_bytes()); }

void BitMatrix::assign_bytes(std::size_t rows, std::span<const std::uint8_t> bytes) {
  const std::size_t nbytes = row_bytes();
  if (bytes.size() != rows * nbytes)
    throw FormatError("bit matrix has " + std::to_string(bytes.size()) + " bytes, expected " +
                      std::to_string(rows * nbytes) + " for " + std::to_string(rows) + " rows of " +
                      std::to_string(bits_) + " bits");
  words_.assign(rows * stride_, 0);
  rows_ = rows;
  const std::uint8_t mask = last_byte_mask(bits_);
  for (std::size_t r = 0; r < rows; ++r) {
    const std::uint8_t* src = bytes.data() + r * nbytes;
    if (nbytes > 0 && (src[nbytes - 1] & ~mask) != 0)
      throw FormatError("row " + std::to_string(r) + ": padding bits past bit " + std::to_string(bits_) + " are set");
    std::memcpy(row(r), src, nbytes);
  }
}

std::vector<std::uint8_t> BitMatrix::to_bytes() const {
  const std::size_t nbytes = row_bytes();
  std::vector<std::uint8_t> out(rows_ * nbytes);
  for (std::size_t r = 0; r < rows_; ++r) copy_row_bytes(r, out.data() + r * nbytes);
  return out;
}

bool BitMatrix::padding_dirty() const {
  if (stride_ == 0) return false;
  const std::uint64_t mask = last_word_mask(bits_);
  for (std::size_t r = 0; r < rows_; ++r)
    if ((row(r)[stride_ - 1] & ~mask) != 0) return true;
  return false;
}

std::string to_hex(std::span<const std::uint8_t> bytes) {
  static constexpr char digits[] = "0123456789abcdef";
  std::string out(bytes.size() * 2, '0');
  for (std::size_t i = 0; i < bytes.size(); ++i) {
    out[2 * i] = digits[bytes[i] >> 4];
    out[2 * i + 1] = digits[bytes[i] & 0xF];
  }
  return out;
}

std::vector<std::uint8_t> from_hex(std::string_view hex, std::string_view what) {
  auto nibble = [&](char c) -> std::uint8_t {
    if (c >= '0' && c <= '9') return static_cast<std::uint8_t>(c - '0');
    if (c >= 'a' && c <= 'f') return static_cast<std::uint8_t>(c - 'a' + 10);
    if (c >= 'A' && c <= 'F') return static_cast<std::uint8_t>(c - 'A' + 10);
    throw FormatError(std::string(what) + ": '" + std::string(1, c) + "' is not a hexadecimal digit");
  };
  if (hex.size() % 2 != 0)
    throw FormatError(std::string(what) + ": odd number of hexadecimal digits (" + std::to_string(hex.size()) + ")");
  std::vector<std::uint8_t> out(hex.size() / 2);
  for (std::size_t i = 0; i < out.size(); ++i)
    out[i] = static_cast<std::uint8_t>((nibble(hex[2 * i]) << 4) | nibble(hex[2 * i + 1]));
  return out;
}

}  // namespace vpr

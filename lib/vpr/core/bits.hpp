// Packed bit strings of arbitrary width and matrices of them.
//
// Bit order (the same in memory and in every file format): bit i of a string lives in byte i/8 at
// position i%8 (least significant first). In memory a string occupies words_for(bits) little-endian
// 64-bit words, so word w holds bytes 8w..8w+7 and bit i is (word[i/64] >> (i%64)) & 1. Bits past the
// width (padding) are always zero; every reader enforces that.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace vpr {

constexpr std::size_t words_for(std::size_t bits) { return (bits + 63) / 64; }
constexpr std::size_t bytes_for(std::size_t bits) { return (bits + 7) / 8; }

// Counting the ones of every bit position over many rows, 8 positions per 64-bit addition:
// kByteSpread[v] holds bit k of v in byte k, so adding kByteSpread[byte] to a 64-bit lane counts 8 bit
// positions at once in 8 byte counters. spread_add() adds one row of `words` 64-bit words to 8 * words
// lanes; spread_flush() adds the lanes to counts[0, 64 * words) (counts[b] = ones of bit b) and clears
// them, and must run before any lane has taken more than kSpreadMaxAdds rows (a byte overflows).
inline constexpr std::array<std::uint64_t, 256> kByteSpread = [] {
  std::array<std::uint64_t, 256> t{};
  for (std::size_t v = 0; v < 256; ++v)
    for (std::size_t k = 0; k < 8; ++k)
      if ((v >> k) & 1U) t[v] |= std::uint64_t{1} << (8 * k);
  return t;
}();
inline constexpr std::size_t kSpreadMaxAdds = 255;
inline void spread_add(const std::uint64_t* row, std::size_t words, std::uint64_t* lanes) {
  for (std::size_t w = 0; w < words; ++w) {
    std::uint64_t x = row[w];
    for (std::size_t t = 0; t < 8; ++t, x >>= 8) lanes[w * 8 + t] += kByteSpread[x & 0xFFU];
  }
}
inline void spread_flush(std::uint64_t* lanes, std::size_t words, std::uint32_t* counts) {
  for (std::size_t l = 0; l < words * 8; ++l) {
    for (std::size_t k = 0; k < 8; ++k) counts[l * 8 + k] += static_cast<std::uint32_t>((lanes[l] >> (8 * k)) & 0xFFU);
    lanes[l] = 0;
  }
}

// Allocator that returns 64-byte aligned storage (a cache line, one AVX-512 register).
template <class T>
struct AlignedAllocator {
  using value_type = T;
  static constexpr std::align_val_t alignment{64};
  AlignedAllocator() noexcept = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) noexcept {}  // NOLINT(google-explicit-constructor)
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), alignment)); }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, alignment); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const noexcept {
    return true;
  }
};

// rows x bits matrix of packed bit strings, each row padded to whole 64-bit words, contiguous and
// 64-byte aligned. Row r starts at data() + r * stride_words().
class BitMatrix {
 public:
  BitMatrix() = default;
  explicit BitMatrix(std::size_t bits, std::size_t rows = 0)
      : bits_(bits), stride_(words_for(bits)), rows_(rows), words_(rows * stride_, 0) {}

  std::size_t bits() const { return bits_; }
  std::size_t rows() const { return rows_; }
  std::size_t stride_words() const { return stride_; }
  std::size_t row_bytes() const { return bytes_for(bits_); }
  bool empty() const { return rows_ == 0; }

  const std::uint64_t* data() const { return words_.data(); }
  std::uint64_t* data() { return words_.data(); }
  const std::uint64_t* row(std::size_t r) const { return words_.data() + r * stride_; }
  std::uint64_t* row(std::size_t r) { return words_.data() + r * stride_; }

  bool get(std::size_t r, std::size_t bit) const { return (row(r)[bit / 64] >> (bit % 64)) & 1U; }
  void set(std::size_t r, std::size_t bit, bool value) {
    const std::uint64_t mask = std::uint64_t{1} << (bit % 64);
    if (value)
      row(r)[bit / 64] |= mask;
    else
      row(r)[bit / 64] &= ~mask;
  }

  void resize(std::size_t rows) {
    words_.resize(rows * stride_, 0);
    rows_ = rows;
  }
  void reserve(std::size_t rows) { words_.reserve(rows * stride_); }
  void clear() { resize(0); }

  // Appends one row from row_bytes() bytes in file order. Throws FormatError if padding bits are set.
  void push_back_bytes(std::span<const std::uint8_t> bytes);
  // Copies row r into row_bytes() bytes in file order.
  void copy_row_bytes(std::size_t r, std::uint8_t* out) const;
  // Sets the rows from rows * row_bytes() bytes in file order (replacing the contents).
  void assign_bytes(std::size_t rows, std::span<const std::uint8_t> bytes);
  // All rows as rows * row_bytes() bytes in file order.
  std::vector<std::uint8_t> to_bytes() const;
  // True if some padding bit past the width is set in some row (an invariant violation).
  bool padding_dirty() const;

  friend bool operator==(const BitMatrix& a, const BitMatrix& b) {
    return a.bits_ == b.bits_ && a.rows_ == b.rows_ && a.words_ == b.words_;
  }

 private:
  std::size_t bits_ = 0;
  std::size_t stride_ = 0;
  std::size_t rows_ = 0;
  std::vector<std::uint64_t, AlignedAllocator<std::uint64_t>> words_;
};

// Lower-case hexadecimal of bytes in file order, and back (throws FormatError naming `what`).
std::string to_hex(std::span<const std::uint8_t> bytes);
std::vector<std::uint8_t> from_hex(std::string_view hex, std::string_view what);

}  // namespace vpr

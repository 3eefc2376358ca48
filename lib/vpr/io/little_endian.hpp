// Internal: little-endian serialisation helpers shared by the binary codecs.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>

namespace vpr::io::detail {

// Appends little-endian values to a byte buffer (the host is little-endian; see bits.cpp).
class ByteWriter {
 public:
  explicit ByteWriter(std::vector<std::uint8_t>& out) : out_(out) {}
  template <class T>
  void put(T value) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
    out_.insert(out_.end(), p, p + sizeof(T));
  }
  void put_bytes(const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    out_.insert(out_.end(), p, p + n);
  }

 private:
  std::vector<std::uint8_t>& out_;
};

// Reads little-endian values from a byte range, throwing FormatError("<what>: ...") past its end.
class ByteReader {
 public:
  ByteReader(const std::uint8_t* data, std::size_t size, std::string what)
      : p_(data), end_(data + size), what_(std::move(what)) {}
  std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }
  template <class T>
  T get(const char* field) {
    T value;
    std::memcpy(&value, take(sizeof(T), field), sizeof(T));
    return value;
  }
  const std::uint8_t* take(std::size_t n, const char* field) {
    if (n > remaining())
      throw FormatError(what_ + ": " + field + ": needs " + std::to_string(n) + " bytes, record has " +
                        std::to_string(remaining()) + " left");
    const std::uint8_t* at = p_;
    p_ += n;
    return at;
  }
  const std::string& what() const { return what_; }

 private:
  const std::uint8_t* p_;
  const std::uint8_t* end_;
  std::string what_;
};

}  // namespace vpr::io::detail

// Checksummed binary I/O for index files (formats/index.md): every byte written or read passes
// through a running CRC-32 and a byte count, which the trailer records and the reader verifies.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <vpr/core/bits.hpp>
#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::search {

class PayloadWriter {
 public:
  explicit PayloadWriter(io::ByteSink& sink) : sink_(sink) {}
  void write(const void* data, std::size_t n) {
    sink_.write(data, n);
    crc_ = io::crc32_update(crc_, data, n);
    written_ += n;
  }
  template <class T>
  void put(T value) {
    write(&value, sizeof value);  // the host is little-endian (bits.cpp checks)
  }
  // Every row of `m` (all of its words, padding included).
  void put_rows(const BitMatrix& m) { write(m.data(), m.rows() * m.stride_words() * sizeof(std::uint64_t)); }
  std::uint64_t written() const { return written_; }
  std::uint32_t crc() const { return crc_; }

 private:
  io::ByteSink& sink_;
  std::uint32_t crc_ = 0;
  std::uint64_t written_ = 0;
};

class PayloadReader {
 public:
  explicit PayloadReader(io::ByteSource& source) : source_(source) {}
  // Reads exactly n bytes; TruncatedError naming the file and `what` at the end of input.
  void read(void* out, std::size_t n, const std::string& what) {
    source_.read_exact(out, n, what);
    crc_ = io::crc32_update(crc_, out, n);
    read_ += n;
  }
  template <class T>
  T get(const std::string& what) {
    T value;
    read(&value, sizeof value, what);
    return value;
  }
  // Reads `n` elements into `out` (replacing it), growing it as the bytes arrive so that a corrupt
  // count fails with "truncated" before it allocates more than the input holds.
  template <class T, class A>
  void get_vector(std::vector<T, A>& out, std::uint64_t n, const std::string& what) {
    out.clear();
    out.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(n, bytes_left() / sizeof(T))));
    const std::uint64_t chunk = std::max<std::uint64_t>(1, kChunkBytes / sizeof(T));
    for (std::uint64_t done = 0; done < n;) {
      const std::uint64_t take = std::min(chunk, n - done);
      out.resize(static_cast<std::size_t>(done + take));
      read(out.data() + done, static_cast<std::size_t>(take * sizeof(T)), what);
      done += take;
    }
  }
  // Reads `n` bytes into a string, growing it likewise.
  std::string get_string(std::uint64_t n, const std::string& what) {
    std::string out;
    for (std::uint64_t done = 0; done < n;) {
      const std::uint64_t take = std::min(kChunkBytes, n - done);
      out.resize(static_cast<std::size_t>(done + take));
      read(out.data() + done, static_cast<std::size_t>(take), what);
      done += take;
    }
    return out;
  }
  // Appends `rows` rows to `m` (whole words per row), growing it likewise.
  void get_rows(BitMatrix& m, std::uint64_t rows, const std::string& what) {
    const std::uint64_t row_bytes = 8 * std::max<std::size_t>(1, m.stride_words());
    m.reserve(m.rows() + static_cast<std::size_t>(std::min<std::uint64_t>(rows, bytes_left() / row_bytes)));
    const std::uint64_t chunk = std::max<std::uint64_t>(1, kChunkBytes / row_bytes);
    for (std::uint64_t done = 0; done < rows;) {
      const std::uint64_t take = std::min(chunk, rows - done);
      const std::size_t at = m.rows();
      m.resize(at + static_cast<std::size_t>(take));
      read(m.row(at), static_cast<std::size_t>(take * m.stride_words() * sizeof(std::uint64_t)), what);
      done += take;
    }
  }
  // The size of the whole input when known (a regular file): vectors it announces are then
  // reserved at once, up to the bytes still to come, instead of regrowing, which held the old and
  // the new copy at once (a 10M-descriptor bf index loaded at 1.8x its size). Unknown (a pipe): 0.
  void set_input_size(std::uint64_t bytes) { input_size_ = bytes; }
  // The minor format version of the file being read (a payload whose layout changed within the
  // major version reads by it); 0xFFFF (the default) = the newest.
  void set_minor_version(std::uint16_t minor) { minor_ = minor; }
  std::uint16_t minor_version() const { return minor_; }
  // A FormatError "<file>: <message>".
  [[noreturn]] void fail(const std::string& message) const { throw FormatError(source_.name() + ": " + message); }
  const std::string& name() const { return source_.name(); }
  std::uint64_t consumed() const { return read_; }
  std::uint32_t crc() const { return crc_; }

 private:
  // Buffers grow by at most this much before the bytes to fill them have arrived.
  static constexpr std::uint64_t kChunkBytes = 1U << 20;
  std::uint64_t bytes_left() const { return input_size_ > read_ ? input_size_ - read_ : 0; }
  io::ByteSource& source_;
  std::uint64_t input_size_ = 0;
  std::uint16_t minor_ = 0xFFFF;
  std::uint32_t crc_ = 0;
  std::uint64_t read_ = 0;
};

}  // namespace vpr::search

// Reading and writing descriptor sets in any of the three encodings (formats/descriptor-set*.md).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::io {

enum class Encoding { stream, hdf5, text };
std::string to_string(Encoding e);  // "stream", "h5", "text"
// Parses "stream", "h5" (or "hdf5"), "text"; throws UsageError.
Encoding parse_encoding(const std::string& s);
// The encoding `-O auto` chooses for an output path: .h5/.hdf5 -> hdf5, .jsonl -> text, else stream.
Encoding encoding_for_path(const std::string& path);
// The encoding whose magic starts `bytes` (formats/README.md), or nullopt.
std::optional<Encoding> detect_encoding(std::span<const std::uint8_t> bytes);
// True for the binary encodings (refused on a terminal without -f).
inline bool is_binary(Encoding e) { return e != Encoding::text; }

class DescriptorReader {
 public:
  virtual ~DescriptorReader() = default;
  virtual const Header& header() const = 0;
  virtual Encoding encoding() const = 0;
  virtual FormatVersion version() const = 0;  // of the file
  // Number of images if the encoding knows it up front (HDF5), for progress bars.
  virtual std::optional<std::uint64_t> image_count() const { return std::nullopt; }
  // Reads the next record into `out` (validated against the header). Returns false after the last
  // record, once the end of the set has been checked (end record, count, checksum). Throws
  // FormatError / TruncatedError naming the file and the record.
  virtual bool next(ImageRecord& out) = 0;
  const std::string& name() const { return name_; }

 protected:
  explicit DescriptorReader(std::string name) : name_(std::move(name)) {}
  std::string name_;
};

class DescriptorWriter {
 public:
  virtual ~DescriptorWriter() = default;
  // Appends one record; validates it against the header first (FormatError).
  virtual void write(const ImageRecord& record) = 0;
  // Writes the end of the set and makes the output appear under its final name. A writer destroyed
  // without finish() leaves no output file.
  virtual void finish() = 0;
  const std::string& name() const { return name_; }

 protected:
  explicit DescriptorWriter(std::string name) : name_(std::move(name)) {}
  std::string name_;
};

// Opens `path` ("-" = stdin) and detects its encoding from the magic bytes.
std::unique_ptr<DescriptorReader> open_reader(const std::string& path);
// The same on a source that is already open (and maybe peeked at, never read from).
std::unique_ptr<DescriptorReader> open_reader(std::unique_ptr<ByteSource> source);
// Creates `path` ("-" = stdout) in `encoding`, writing `header` (validated first).
std::unique_ptr<DescriptorWriter> open_writer(const std::string& path, Encoding encoding, const Header& header);

// Whole sets in memory (tests, small tools).
DescriptorSet read_set(const std::string& path);
void write_set(const std::string& path, Encoding encoding, const DescriptorSet& set);

}  // namespace vpr::io

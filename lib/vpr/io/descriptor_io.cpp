// Encoding detection and dispatch (formats/README.md, "Encoding detection").
#include <vpr/io/descriptor_io.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <vpr/core/error.hpp>
#include <vpr/io/codecs.hpp>

namespace vpr::io {

namespace {
constexpr std::array<std::uint8_t, 8> kStreamMagic{0x89, 'V', 'P', 'R', 'D', 'S', '\r', '\n'};
constexpr std::array<std::uint8_t, 8> kHdf5Magic{0x89, 'H', 'D', 'F', '\r', '\n', 0x1A, '\n'};

bool starts_with(std::span<const std::uint8_t> bytes, const std::array<std::uint8_t, 8>& magic) {
  return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
}

bool ends_with(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  return std::equal(suffix.rbegin(), suffix.rend(), s.rbegin(),
                    [](char want, char have) { return std::tolower(static_cast<unsigned char>(have)) == want; });
}

std::string hex_preview(std::span<const std::uint8_t> bytes) {
  std::string out;
  for (std::size_t i = 0; i < std::min<std::size_t>(bytes.size(), 8); ++i) {
    char b[4];
    std::snprintf(b, sizeof b, "%02x", bytes[i]);
    if (i) out += ' ';
    out += b;
  }
  return out;
}
}  // namespace

std::string to_string(Encoding e) {
  switch (e) {
    case Encoding::stream:
      return "stream";
    case Encoding::hdf5:
      return "h5";
    case Encoding::text:
      return "text";
  }
  return "?";
}

Encoding parse_encoding(const std::string& s) {
  if (s == "stream") return Encoding::stream;
  if (s == "h5" || s == "hdf5") return Encoding::hdf5;
  if (s == "text") return Encoding::text;
  throw UsageError("unknown output format '" + s + "' (expected auto, stream, h5 or text)");
}

Encoding encoding_for_path(const std::string& path) {
  if (ends_with(path, ".h5") || ends_with(path, ".hdf5")) return Encoding::hdf5;
  if (ends_with(path, ".jsonl")) return Encoding::text;
  return Encoding::stream;
}

std::optional<Encoding> detect_encoding(std::span<const std::uint8_t> bytes) {
  if (starts_with(bytes, kStreamMagic)) return Encoding::stream;
  if (starts_with(bytes, kHdf5Magic)) return Encoding::hdf5;
  for (std::uint8_t b : bytes) {
    if (b == '{') return Encoding::text;
    if (b != ' ' && b != '\t' && b != '\r' && b != '\n') return std::nullopt;
  }
  return std::nullopt;
}

std::unique_ptr<DescriptorReader> open_reader(const std::string& path) {
  return open_reader(std::make_unique<ByteSource>(path));
}

std::unique_ptr<DescriptorReader> open_reader(std::unique_ptr<ByteSource> source) {
  const std::string path = source->path();
  // Enough to see past leading blank lines of a text file.
  const auto head = source->peek(256);
  if (head.empty()) throw TruncatedError(source->name() + ": truncated: empty input, not a descriptor set");
  const auto encoding = detect_encoding(head);
  if (!encoding && head.size() < kStreamMagic.size() &&
      (std::equal(head.begin(), head.end(), kStreamMagic.begin()) ||
       std::equal(head.begin(), head.end(), kHdf5Magic.begin())))
    throw TruncatedError(source->name() + ": truncated: input ends inside the magic bytes");
  if (!encoding)
    throw FormatError(source->name() + ": not a descriptor set (unrecognised first bytes " + hex_preview(head) + ")");
  switch (*encoding) {
    case Encoding::stream:
      return detail::make_stream_reader(std::move(source));
    case Encoding::text:
      return detail::make_text_reader(std::move(source));
    case Encoding::hdf5:
      // HDF5 reads files in place; a pipe (stdin, a FIFO, a process substitution) is read into memory.
      if (is_std_stream(path) || !std::filesystem::is_regular_file(path)) {
        const std::string name = source->name();
        return detail::make_hdf5_reader_image(source->read_all(), name);
      }
      source.reset();
      return detail::make_hdf5_reader_file(path, path);
  }
  throw FormatError(path + ": unsupported encoding");
}

std::unique_ptr<DescriptorWriter> open_writer(const std::string& path, Encoding encoding, const Header& header) {
  switch (encoding) {
    case Encoding::stream:
      return detail::make_stream_writer(path, header);
    case Encoding::text:
      return detail::make_text_writer(path, header);
    case Encoding::hdf5:
      return detail::make_hdf5_writer(path, header);
  }
  throw UsageError("unsupported encoding");
}

DescriptorSet read_set(const std::string& path) {
  auto reader = open_reader(path);
  DescriptorSet set;
  set.header = reader->header();
  ImageRecord record;
  while (reader->next(record)) set.images.push_back(std::move(record));
  return set;
}

void write_set(const std::string& path, Encoding encoding, const DescriptorSet& set) {
  auto writer = open_writer(path, encoding, set.header);
  for (const auto& record : set.images) writer->write(record);
  writer->finish();
}

}  // namespace vpr::io

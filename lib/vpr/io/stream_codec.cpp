// Implements formats/descriptor-set.md sec. 4 (the stream encoding).
#include <zlib.h>

#include <array>
#include <cstring>
#include <limits>

#include <nlohmann/json.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/io/codecs.hpp>
#include <vpr/io/little_endian.hpp>

namespace vpr::io::detail {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic{0x89, 'V', 'P', 'R', 'D', 'S', '\r', '\n'};
constexpr std::uint32_t kMaxHeaderBytes = 64U << 20;
constexpr std::size_t kRecordHeadBytes = 12;
constexpr std::size_t kEndPayloadBytes = 12;
constexpr std::size_t kKeypointBytes = 24;
// Payloads are read in pieces of at most this size, so that the buffer grows with the bytes that
// arrive, never with a declared length alone (formats/descriptor-set.md sec. 4).
constexpr std::size_t kReadChunk = 1U << 20;

using Tag = std::array<char, 4>;
constexpr Tag kImageTag{'I', 'M', 'G', '1'};
constexpr Tag kEndTag{'E', 'N', 'D', '!'};

std::string tag_text(const Tag& tag) {
  std::string s;
  for (char c : tag) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x20 && u < 0x7F) {
      s += c;
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", u);
      s += hex;
    }
  }
  return s;
}

class StreamWriter final : public DescriptorWriter {
 public:
  StreamWriter(const std::string& path, const Header& header) : DescriptorWriter(""), sink_(path), header_(header) {
    name_ = sink_.name();
    validate(header_, name_);
    const std::string json = to_json(header_).dump();
    if (json.size() > kMaxHeaderBytes) throw FormatError(name_ + ": header JSON exceeds 64 MiB");
    buf_.clear();
    ByteWriter w(buf_);
    w.put_bytes(kMagic.data(), kMagic.size());
    w.put(kDescriptorSetVersion.major);
    w.put(kDescriptorSetVersion.minor);
    w.put(static_cast<std::uint32_t>(json.size()));
    w.put_bytes(json.data(), json.size());
    emit();
  }

  void write(const ImageRecord& r) override {
    validate(r, header_, name_ + ": record " + std::to_string(count_));
    const std::size_t n = r.size();
    buf_.clear();
    ByteWriter w(buf_);
    w.put_bytes(kImageTag.data(), 4);
    w.put(std::uint64_t{0});  // payload length, patched below
    w.put(r.id);
    w.put(static_cast<std::uint32_t>(r.name.size()));
    w.put_bytes(r.name.data(), r.name.size());
    w.put(r.width);
    w.put(r.height);
    w.put(static_cast<std::uint32_t>(n));
    for (const Keypoint& k : r.keypoints) {
      w.put(k.x);
      w.put(k.y);
      w.put(k.size);
      w.put(k.angle);
      w.put(k.response);
      w.put(k.octave);
    }
    const auto desc = r.descriptors.to_bytes();
    w.put_bytes(desc.data(), desc.size());
    w.put_bytes(r.cue_values.data(), r.cue_values.size() * sizeof(float));
    const auto cue = r.cue_bits.to_bytes();
    w.put_bytes(cue.data(), cue.size());
    const std::uint64_t payload = buf_.size() - kRecordHeadBytes;
    std::memcpy(buf_.data() + 4, &payload, sizeof payload);
    emit();
    ++count_;
  }

  void finish() override {
    buf_.clear();
    ByteWriter w(buf_);
    w.put_bytes(kEndTag.data(), 4);
    w.put(std::uint64_t{kEndPayloadBytes});
    w.put(count_);
    w.put(crc_);  // CRC of everything before this record
    sink_.write(buf_.data(), buf_.size());
    sink_.commit();
  }

 private:
  void emit() {
    crc_ = crc32_update(crc_, buf_.data(), buf_.size());
    sink_.write(buf_.data(), buf_.size());
  }

  ByteSink sink_;
  Header header_;
  std::vector<std::uint8_t> buf_;
  std::uint64_t count_ = 0;
  std::uint32_t crc_ = 0;
};

class StreamReader final : public DescriptorReader {
 public:
  explicit StreamReader(std::unique_ptr<ByteSource> source)
      : DescriptorReader(source->name()), src_(std::move(source)) {
    std::array<std::uint8_t, 16> pre{};
    read_exact(pre.data(), pre.size(), "the preamble");
    if (std::memcmp(pre.data(), kMagic.data(), kMagic.size()) != 0)
      throw FormatError(name_ + ": not a descriptor stream (bad magic bytes)");
    std::memcpy(&version_.major, pre.data() + 8, 2);
    std::memcpy(&version_.minor, pre.data() + 10, 2);
    check_readable_version(version_, name_);
    std::uint32_t header_len = 0;
    std::memcpy(&header_len, pre.data() + 12, 4);
    if (header_len > kMaxHeaderBytes)
      throw FormatError(name_ + ": header length " + std::to_string(header_len) + " exceeds the 64 MiB limit");
    std::string json = read_payload(header_len, "the header");
    nlohmann::json j;
    try {
      j = json_fields::parse(json, name_ + ": header");
    } catch (const nlohmann::json::exception& e) {
      throw FormatError(name_ + ": header: invalid JSON: " + e.what());
    }
    header_ = header_from_json(j, name_ + ": header");
  }

  const Header& header() const override { return header_; }
  Encoding encoding() const override { return Encoding::stream; }
  FormatVersion version() const override { return version_; }

  bool next(ImageRecord& out) override {
    if (done_) return false;
    for (;;) {
      const std::uint32_t crc_before = crc_;
      std::array<std::uint8_t, kRecordHeadBytes> head{};
      const std::size_t got = src_->read(head.data(), head.size());
      crc_ = crc32_update(crc_, head.data(), got);
      if (got == 0)
        throw TruncatedError(name_ + ": truncated: input ends after " + std::to_string(count_) +
                             " records without the end record");
      if (got < head.size())
        throw TruncatedError(name_ + ": truncated: input ends inside the head of record " + std::to_string(count_));
      Tag tag;
      std::memcpy(tag.data(), head.data(), 4);
      std::uint64_t length = 0;
      std::memcpy(&length, head.data() + 4, 8);
      if (tag == kImageTag) {
        const std::string what = name_ + ": record " + std::to_string(count_);
        std::string payload = read_payload(length, "record " + std::to_string(count_));
        decode_image(payload, what, out);
        ++count_;
        return true;
      }
      if (tag == kEndTag) {
        finish_end(length, crc_before);
        return false;
      }
      if (version_.minor <= kDescriptorSetVersion.minor || version_.major != kDescriptorSetVersion.major)
        throw FormatError(name_ + ": unknown record tag '" + tag_text(tag) + "' after record " +
                          std::to_string(count_) + " (not defined in format version " + version_.str() + ")");
      skip(length, "record with tag '" + tag_text(tag) + "'");
    }
  }

 private:
  void read_exact(void* out, std::size_t n, const std::string& what) {
    src_->read_exact(out, n, what);
    crc_ = crc32_update(crc_, out, n);
  }

  // Reads a payload of a declared length, growing the buffer only as bytes actually arrive, so a
  // corrupt length cannot make us allocate more than the input holds.
  std::string read_payload(std::uint64_t length, const std::string& what) {
    std::string data;
    std::uint64_t left = length;
    while (left > 0) {
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(left, kReadChunk));
      const std::size_t at = data.size();
      data.resize(at + take);
      const std::size_t got = src_->read(data.data() + at, take);
      crc_ = crc32_update(crc_, data.data() + at, got);
      if (got < take)
        throw TruncatedError(name_ + ": truncated: input ends inside " + what + " (" +
                             std::to_string(length - left + got) + " of " + std::to_string(length) + " bytes)");
      left -= take;
    }
    return data;
  }

  void skip(std::uint64_t length, const std::string& what) {
    std::array<std::uint8_t, 1 << 16> chunk{};
    std::uint64_t left = length;
    while (left > 0) {
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(left, chunk.size()));
      read_exact(chunk.data(), take, what);
      left -= take;
    }
  }

  void decode_image(const std::string& payload, const std::string& what, ImageRecord& r) {
    ByteReader in(reinterpret_cast<const std::uint8_t*>(payload.data()), payload.size(), what);
    r.id = in.get<std::uint64_t>("id");
    const auto name_len = in.get<std::uint32_t>("name length");
    const auto* name = in.take(name_len, "name");
    r.name.assign(reinterpret_cast<const char*>(name), name_len);
    r.width = in.get<std::uint32_t>("width");
    r.height = in.get<std::uint32_t>("height");
    const auto n = in.get<std::uint32_t>("keypoint count");
    const std::string rec = what + " (image '" + r.name + "')";
    // Check the declared count against the bytes that remain before allocating anything.
    const std::uint64_t per_kp = kKeypointBytes + bytes_for(header_.descriptor_bits) +
                                 4ULL * header_.cue_values.size() + bytes_for(header_.cue_bits);
    if (std::uint64_t{n} * per_kp != in.remaining())
      throw FormatError(rec + ": " + std::to_string(n) + " keypoints need " +
                        std::to_string(std::uint64_t{n} * per_kp) + " bytes after the name, record has " +
                        std::to_string(in.remaining()));
    r.keypoints.resize(n);
    for (Keypoint& k : r.keypoints) {
      k.x = in.get<float>("x");
      k.y = in.get<float>("y");
      k.size = in.get<float>("size");
      k.angle = in.get<float>("angle");
      k.response = in.get<float>("response");
      k.octave = in.get<std::int32_t>("octave");
    }
    const std::size_t db = bytes_for(header_.descriptor_bits) * n;
    r.descriptors = BitMatrix(header_.descriptor_bits);
    try {
      r.descriptors.assign_bytes(n, {in.take(db, "descriptors"), db});
    } catch (const FormatError& e) {
      throw FormatError(rec + ": descriptors: " + e.what());
    }
    r.cue_values.resize(std::size_t{n} * header_.cue_values.size());
    const std::size_t vb = r.cue_values.size() * sizeof(float);
    const std::uint8_t* values = in.take(vb, "cue values");
    if (vb > 0) std::memcpy(r.cue_values.data(), values, vb);  // data() may be null when empty
    r.cue_bits = BitMatrix(header_.cue_bits);
    if (header_.cue_bits > 0) {
      const std::size_t cb = bytes_for(header_.cue_bits) * n;
      try {
        r.cue_bits.assign_bytes(n, {in.take(cb, "cue bits"), cb});
      } catch (const FormatError& e) {
        throw FormatError(rec + ": cue bits: " + e.what());
      }
    }
    validate(r, header_, rec);
  }

  void finish_end(std::uint64_t length, std::uint32_t crc_before) {
    if (length < kEndPayloadBytes || (length != kEndPayloadBytes && version_.minor <= kDescriptorSetVersion.minor))
      throw FormatError(name_ + ": end record has " + std::to_string(length) + " payload bytes, expected " +
                        std::to_string(kEndPayloadBytes));
    std::array<std::uint8_t, kEndPayloadBytes> end{};
    read_exact(end.data(), end.size(), "the end record");
    skip(length - kEndPayloadBytes, "the end record");
    std::uint64_t count = 0;
    std::uint32_t crc = 0;
    std::memcpy(&count, end.data(), 8);
    std::memcpy(&crc, end.data() + 8, 4);
    if (count != count_)
      throw FormatError(name_ + ": end record counts " + std::to_string(count) + " records, the stream holds " +
                        std::to_string(count_));
    if (crc != crc_before) throw FormatError(name_ + ": checksum mismatch: the stream is corrupt");
    if (!src_->peek(1).empty()) throw FormatError(name_ + ": unexpected data after the end record");
    done_ = true;
  }

  std::unique_ptr<ByteSource> src_;
  Header header_;
  FormatVersion version_;
  std::uint64_t count_ = 0;
  std::uint32_t crc_ = 0;
  bool done_ = false;
};

}  // namespace

std::unique_ptr<DescriptorReader> make_stream_reader(std::unique_ptr<ByteSource> source) {
  return std::make_unique<StreamReader>(std::move(source));
}

std::unique_ptr<DescriptorWriter> make_stream_writer(const std::string& path, const Header& header) {
  return std::make_unique<StreamWriter>(path, header);
}

}  // namespace vpr::io::detail

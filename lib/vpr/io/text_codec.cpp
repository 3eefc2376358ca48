// Implements formats/descriptor-set-text.md (the text encoding, JSON Lines).
#include <charconv>
#include <cmath>
#include <limits>
#include <optional>

#include <nlohmann/json.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/io/codecs.hpp>

namespace vpr::io::detail {

namespace {

using nlohmann::json;
// Record lines keep the order of the spec (id, name, ...) for a person reading them.
using ordered = nlohmann::ordered_json;

// The shortest decimal that reads back as exactly `f` when parsed as a double and narrowed to
// float (what the reader does), so files stay readable ("0.1", not "0.10000000149011612").
double float_value(float f) {
  char buf[64];
  auto res = std::to_chars(buf, buf + sizeof buf, f);
  const double d = parse_number<double>(std::string_view(buf, static_cast<std::size_t>(res.ptr - buf)))
                       .value_or(static_cast<double>(f));  // to_chars wrote it: a number, unless f is not finite
  if (static_cast<float>(d) == f) return d;
  return static_cast<double>(f);  // exact; never taken in practice, kept for the guarantee
}

float get_float(const json& v, const std::string& what) {
  if (!v.is_number()) throw FormatError(what + ": expected a number, found " + v.dump());
  const double d = v.get<double>();
  // Doubles from here up round to infinity as floats: (2 - 2^-24) * 2^127, half an ulp past FLT_MAX.
  static const double kFloatOverflow = std::ldexp(2.0 - std::ldexp(1.0, -24), 127);
  if (!std::isfinite(d) || std::fabs(d) >= kFloatOverflow)
    throw FormatError(what + ": " + v.dump() + " is not a finite 32-bit float");
  return static_cast<float>(d);
}

template <class T>
T get_int(const json& v, const std::string& what) {
  if (!v.is_number_integer()) throw FormatError(what + ": expected an integer, found " + v.dump());
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<T>::max()))
      throw FormatError(what + ": " + v.dump() + " is out of range");
    return static_cast<T>(u);
  }
  const auto s = v.get<std::int64_t>();
  if (s < static_cast<std::int64_t>(std::numeric_limits<T>::min()) ||
      (s > 0 && static_cast<std::uint64_t>(s) > static_cast<std::uint64_t>(std::numeric_limits<T>::max())))
    throw FormatError(what + ": " + v.dump() + " is out of range");
  return static_cast<T>(s);
}

const json& member(const json& obj, const char* key, const std::string& what) {
  auto it = obj.find(key);
  if (it == obj.end()) throw FormatError(what + ": missing key '" + key + "'");
  return *it;
}

const json& array_member(const json& obj, const char* key, const std::string& what) {
  const json& v = member(obj, key, what);
  if (!v.is_array()) throw FormatError(what + ": '" + key + "' must be an array");
  return v;
}

void parse_bits(const json& arr, std::size_t n, BitMatrix& out, const std::string& what) {
  if (arr.size() != n)
    throw FormatError(what + ": " + std::to_string(arr.size()) + " strings for " + std::to_string(n) + " keypoints");
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::string at = what + "[" + std::to_string(i) + "]";
    if (!arr[i].is_string()) throw FormatError(at + ": expected a hex string");
    const auto bytes = from_hex(arr[i].get_ref<const std::string&>(), at);
    if (bytes.size() != out.row_bytes())
      throw FormatError(at + ": " + std::to_string(bytes.size()) + " bytes, expected " +
                        std::to_string(out.row_bytes()) + " for " + std::to_string(out.bits()) + " bits");
    try {
      out.push_back_bytes(bytes);
    } catch (const FormatError& e) {
      throw FormatError(at + ": " + e.what());
    }
  }
}

class TextWriter final : public DescriptorWriter {
 public:
  TextWriter(const std::string& path, const Header& header) : DescriptorWriter(""), sink_(path), header_(header) {
    name_ = sink_.name();
    validate(header_, name_);
    ordered pre = {{"vpr", "descriptor-set"},
                   {"encoding", "text"},
                   {"version", kDescriptorSetVersion.str()},
                   {"header", ordered::parse(to_json(header_).dump())}};
    sink_.write(pre.dump() + "\n");
  }

  void write(const ImageRecord& r) override {
    validate(r, header_, name_ + ": record " + std::to_string(count_));
    ordered j = {{"id", r.id}, {"name", r.name}, {"width", r.width}, {"height", r.height}};
    ordered kps = ordered::array();
    for (const Keypoint& k : r.keypoints)
      kps.push_back({float_value(k.x), float_value(k.y), float_value(k.size), float_value(k.angle),
                     float_value(k.response), k.octave});
    j["keypoints"] = std::move(kps);
    j["descriptors"] = hex_rows(r.descriptors);
    if (!header_.cue_values.empty()) {
      const std::size_t c = header_.cue_values.size();
      ordered values = ordered::array();
      for (std::size_t i = 0; i < r.size(); ++i) {
        ordered row = ordered::array();
        for (std::size_t k = 0; k < c; ++k) row.push_back(float_value(r.cue_values[i * c + k]));
        values.push_back(std::move(row));
      }
      j["cue_values"] = std::move(values);
    }
    if (header_.cue_bits > 0) j["cue_bits"] = hex_rows(r.cue_bits);
    sink_.write(j.dump() + "\n");
    ++count_;
  }

  void finish() override {
    sink_.write(ordered{{"end", {{"images", count_}}}}.dump() + "\n");
    sink_.commit();
  }

 private:
  static ordered hex_rows(const BitMatrix& m) {
    ordered out = ordered::array();
    std::vector<std::uint8_t> bytes(m.row_bytes());
    for (std::size_t i = 0; i < m.rows(); ++i) {
      m.copy_row_bytes(i, bytes.data());
      out.push_back(to_hex(bytes));
    }
    return out;
  }

  ByteSink sink_;
  Header header_;
  std::uint64_t count_ = 0;
};

constexpr std::size_t kMaxTextRecordBytes = std::size_t{8} << 20;

class TextReader final : public DescriptorReader {
 public:
  explicit TextReader(std::unique_ptr<ByteSource> source) : DescriptorReader(source->name()), src_(std::move(source)) {
    json pre;
    if (!next_line(pre)) throw TruncatedError(name_ + ": truncated: empty text input");
    const std::string what = name_ + ": line " + std::to_string(line_no_);
    auto is = [&](const char* key, const char* value) {
      const auto it = pre.find(key);
      return it != pre.end() && it->is_string() && it->get_ref<const std::string&>() == value;
    };
    if (!pre.is_object() || !is("vpr", "descriptor-set") || !is("encoding", "text"))
      throw FormatError(what +
                        ": not a descriptor-set text preamble "
                        "(expected {\"vpr\":\"descriptor-set\",\"encoding\":\"text\",...})");
    const json& v = member(pre, "version", what);
    if (!v.is_string()) throw FormatError(what + ": 'version' must be a string \"MAJOR.MINOR\"");
    version_ = parse_version(v.get<std::string>(), what);
    check_readable_version(version_, name_);
    header_ = header_from_json(member(pre, "header", what), what + ": header");
  }

  const Header& header() const override { return header_; }
  Encoding encoding() const override { return Encoding::text; }
  FormatVersion version() const override { return version_; }

  bool next(ImageRecord& r) override {
    if (done_) return false;
    json j;
    if (!next_line(j))
      throw TruncatedError(name_ + ": truncated: input ends after " + std::to_string(count_) +
                           " records without the end line {\"end\":{\"images\":N}}");
    const std::string what = name_ + ": line " + std::to_string(line_no_);
    if (!j.is_object()) throw FormatError(what + ": expected a JSON object");
    if (j.contains("end")) {
      const json& end = j["end"];
      if (!end.is_object() || !end.contains("images"))
        throw FormatError(what + ": the end line must be {\"end\":{\"images\":N}}");
      const auto n = get_int<std::uint64_t>(end["images"], what + ": end.images");
      if (n != count_)
        throw FormatError(what + ": the end line counts " + std::to_string(n) + " images, the file holds " +
                          std::to_string(count_));
      json extra;
      if (next_line(extra))
        throw FormatError(name_ + ": line " + std::to_string(line_no_) + ": data after the end line");
      done_ = true;
      return false;
    }
    decode(j, what, r);
    ++count_;
    return true;
  }

 private:
  static FormatVersion parse_version(const std::string& s, const std::string& what) {
    const auto v = parse_format_version(s);
    if (!v) throw FormatError(what + ": version '" + printable(s) + "' is not MAJOR.MINOR");
    return *v;
  }

  // Next non-blank line parsed as JSON; false at end of input.
  bool next_line(json& out) {
    std::string line;
    while (lines_.next(line)) {
      line_no_ = lines_.line_number();
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      try {
        // The preamble holds the header one level down.
        out = json_fields::parse(line, name_ + ": line " + std::to_string(line_no_), json_fields::kMaxDepth + 1);
      } catch (const json::exception& e) {
        // A broken last line is where a killed writer or producer stopped: the end line never came.
        if (src_->peek(1).empty())
          throw TruncatedError(name_ + ": truncated: input ends inside line " + std::to_string(line_no_) +
                               ", which is not complete JSON (" + e.what() + ")");
        throw FormatError(name_ + ": line " + std::to_string(line_no_) + ": invalid JSON: " + e.what());
      }
      return true;
    }
    return false;
  }

  void decode(const json& j, const std::string& what, ImageRecord& r) {
    r = ImageRecord::empty_for(header_);
    r.id = get_int<std::uint64_t>(member(j, "id", what), what + ": id");
    const json& name = member(j, "name", what);
    if (!name.is_string()) throw FormatError(what + ": 'name' must be a string");
    r.name = name.get<std::string>();
    r.width = get_int<std::uint32_t>(member(j, "width", what), what + ": width");
    r.height = get_int<std::uint32_t>(member(j, "height", what), what + ": height");
    const std::string rec = what + " (image '" + r.name + "')";
    const json& kps = array_member(j, "keypoints", rec);
    const std::size_t n = kps.size();
    r.keypoints.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const std::string at = rec + ": keypoints[" + std::to_string(i) + "]";
      const json& k = kps[i];
      if (!k.is_array() || k.size() != 6) throw FormatError(at + ": expected [x, y, size, angle, response, octave]");
      Keypoint& kp = r.keypoints[i];
      kp.x = get_float(k[0], at + ".x");
      kp.y = get_float(k[1], at + ".y");
      kp.size = get_float(k[2], at + ".size");
      kp.angle = get_float(k[3], at + ".angle");
      kp.response = get_float(k[4], at + ".response");
      kp.octave = get_int<std::int32_t>(k[5], at + ".octave");
    }
    parse_bits(array_member(j, "descriptors", rec), n, r.descriptors, rec + ": descriptors");
    const std::size_t c = header_.cue_values.size();
    if (c > 0 || j.contains("cue_values")) {
      const json& values = array_member(j, "cue_values", rec);
      if (values.size() != n)
        throw FormatError(rec + ": cue_values: " + std::to_string(values.size()) + " rows for " + std::to_string(n) +
                          " keypoints");
      r.cue_values.reserve(n * c);
      for (std::size_t i = 0; i < n; ++i) {
        const std::string at = rec + ": cue_values[" + std::to_string(i) + "]";
        if (!values[i].is_array() || values[i].size() != c)
          throw FormatError(at + ": expected " + std::to_string(c) + " numbers");
        for (std::size_t k = 0; k < c; ++k) r.cue_values.push_back(get_float(values[i][k], at));
      }
    }
    if (header_.cue_bits > 0 || j.contains("cue_bits")) {
      if (header_.cue_bits == 0) throw FormatError(rec + ": cue_bits given but the header declares no cue bits");
      parse_bits(array_member(j, "cue_bits", rec), n, r.cue_bits, rec + ": cue_bits");
    }
    validate(r, header_, rec);
  }

  std::unique_ptr<ByteSource> src_;
  // A record line holds every keypoint of one image: longer lines than other text formats, still
  // bounded (formats/descriptor-set-text.md).
  LineReader lines_{*src_, kMaxTextRecordBytes};
  Header header_;
  FormatVersion version_;
  std::uint64_t count_ = 0;
  std::uint64_t line_no_ = 0;
  bool done_ = false;
};

}  // namespace

std::unique_ptr<DescriptorReader> make_text_reader(std::unique_ptr<ByteSource> source) {
  return std::make_unique<TextReader>(std::move(source));
}

std::unique_ptr<DescriptorWriter> make_text_writer(const std::string& path, const Header& header) {
  return std::make_unique<TextWriter>(path, header);
}

}  // namespace vpr::io::detail

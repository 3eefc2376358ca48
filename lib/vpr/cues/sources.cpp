// Implements formats/cues.md sec. 5 (path patterns, label and depth maps, column tables).
#include <vpr/cues/sources.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <system_error>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/image/image.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::cues {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// PathPattern

PathPattern::PathPattern(std::string pattern) : text_(std::move(pattern)) {
  std::string literal;
  auto flush = [&] {
    if (!literal.empty()) parts_.emplace_back(Part::literal, std::move(literal));
    literal.clear();
  };
  for (std::size_t i = 0; i < text_.size(); ++i) {
    const char ch = text_[i];
    if (ch == '{' && i + 1 < text_.size() && text_[i + 1] == '{') {
      literal += '{';
      ++i;
    } else if (ch == '}' && i + 1 < text_.size() && text_[i + 1] == '}') {
      literal += '}';
      ++i;
    } else if (ch == '{') {
      const auto close = text_.find('}', i);
      if (close == std::string::npos) throw UsageError("pattern '" + text_ + "': '{' without '}'");
      const std::string field = text_.substr(i + 1, close - i - 1);
      Part part;
      if (field == "path")
        part = Part::path;
      else if (field == "dir")
        part = Part::dir;
      else if (field == "name")
        part = Part::name;
      else if (field == "stem")
        part = Part::stem;
      else
        throw UsageError("pattern '" + text_ + "': unknown placeholder '{" + field +
                         "}' (expected {path}, {dir}, {name} or {stem}; '{{' for a brace)");
      flush();
      parts_.emplace_back(part, std::string());
      i = close;
    } else if (ch == '}') {
      throw UsageError("pattern '" + text_ + "': '}' without '{' (write '}}' for a brace)");
    } else {
      literal += ch;
    }
  }
  flush();
}

std::string PathPattern::expand(const std::string& image_name) const {
  const fs::path p(image_name);
  std::string out;
  for (const auto& [part, literal] : parts_) {
    switch (part) {
      case Part::literal:
        out += literal;
        break;
      case Part::path:
        out += image_name;
        break;
      case Part::dir: {
        const std::string dir = p.parent_path().string();
        out += dir.empty() ? "." : dir;
        break;
      }
      case Part::name:
        out += p.filename().string();
        break;
      case Part::stem:
        out += p.stem().string();
        break;
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// ImageMap

namespace {
// OpenCV's depth codes (image::Pixels::depth), without OpenCV's headers.
constexpr int kDepth8U = 0, kDepth16U = 2, kDepth32F = 5, kDepth64F = 6;
}  // namespace

ImageMap ImageMap::load(const std::string& path, MapKind kind, const image::Limits& limits) {
  const image::Pixels px = image::load(path, image::Mode::unchanged, limits);
  ImageMap m;
  m.depth_ = px.depth;
  switch (m.depth_) {
    case kDepth8U:
      m.type_name_ = "8-bit";
      break;
    case kDepth16U:
      m.type_name_ = "16-bit";
      break;
    case kDepth32F:
      m.type_name_ = "32-bit float";
      break;
    case kDepth64F:
      m.type_name_ = "64-bit float";
      break;
    default:
      m.type_name_ = "of OpenCV depth " + std::to_string(m.depth_);
      break;
  }
  const std::string what = kind == MapKind::label ? "label map" : "depth map";
  const std::string accepted = kind == MapKind::label ? "one channel of 8 or 16 bits (class ids)"
                                                      : "one channel of 8 or 16 bits or 32/64-bit float";
  const bool type_ok = kind == MapKind::label ? (m.depth_ == kDepth8U || m.depth_ == kDepth16U)
                                              : (m.depth_ == kDepth8U || m.depth_ == kDepth16U ||
                                                 m.depth_ == kDepth32F || m.depth_ == kDepth64F);
  if (px.channels != 1 || !type_ok)
    throw FormatError(path + ": a " + what + " must have " + accepted + "; this image has " +
                      std::to_string(px.channels) + " channel" + (px.channels == 1 ? "" : "s") + " of " + m.type_name_ +
                      (px.channels > 1 ? " (a colour image: convert it to class ids)" : ""));
  m.width_ = px.width;
  m.height_ = px.height;
  m.data_ = px.data;
  m.step_ = px.step;
  m.mat_ = px.owner;
  return m;
}

double ImageMap::at(std::uint32_t x, std::uint32_t y) const {
  const unsigned char* row = data_ + std::size_t{y} * step_;
  switch (depth_) {
    case kDepth8U:
      return row[x];
    case kDepth16U: {
      std::uint16_t v;
      std::memcpy(&v, row + std::size_t{x} * 2, 2);
      return v;
    }
    case kDepth32F: {
      float v;
      std::memcpy(&v, row + std::size_t{x} * 4, 4);
      return static_cast<double>(v);
    }
    default: {
      double v;
      std::memcpy(&v, row + std::size_t{x} * 8, 8);
      return v;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// ColumnTable

namespace {

// Splits one line into fields: tabs (TSV, no quoting) or commas (CSV, RFC 4180 quoting).
std::vector<std::string> split_fields(const std::string& line, bool tsv, const std::string& where) {
  std::vector<std::string> out;
  if (tsv) {
    std::size_t at = 0;
    for (;;) {
      const auto tab = line.find('\t', at);
      out.push_back(line.substr(at, tab == std::string::npos ? std::string::npos : tab - at));
      if (tab == std::string::npos) return out;
      at = tab + 1;
    }
  }
  std::string field;
  bool quoted = false, was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        field += ch;
      }
    } else if (ch == '"' && field.empty() && !was_quoted) {
      quoted = was_quoted = true;
    } else if (ch == ',') {
      out.push_back(std::move(field));
      field.clear();
      was_quoted = false;
    } else {
      field += ch;
    }
  }
  if (quoted) throw FormatError(where + ": unterminated quoted field");
  out.push_back(std::move(field));
  return out;
}

std::string trim(const std::string& s) {
  const auto first = s.find_first_not_of(" \t");
  if (first == std::string::npos) return std::string();
  const auto last = s.find_last_not_of(" \t");
  return s.substr(first, last - first + 1);
}

}  // namespace

ColumnTable ColumnTable::load(const std::string& path, const std::vector<std::string>& columns) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw IoError(path + ": is a directory");
  io::ByteSource src(path);  // IoError "<path>: cannot open: ..."
  io::LineReader in(src);    // lines of at most 1 MiB (formats/cues.md, cue tables)
  ColumnTable t;
  t.path_ = path;
  std::string line;
  bool have_header = false, tsv = true;
  std::vector<std::size_t> wanted;  // field index of each wanted column
  std::size_t header_fields = 0;
  std::unordered_map<std::string, std::size_t> first_line;
  while (in.next(line)) {
    const std::size_t line_no = in.line_number();
    const std::string where = in.where();
    if (trim(line).empty()) continue;
    if (!have_header) {
      std::string head = line;
      const auto first = head.find_first_not_of(" \t");
      if (head[first] == '#') head = head.substr(first + 1);
      tsv = head.find('\t') != std::string::npos;
      auto names = split_fields(head, tsv, where);
      for (auto& n : names) n = trim(n);
      header_fields = names.size();
      if (header_fields < 2)
        throw FormatError(where + ": the header names " + std::to_string(header_fields) +
                          " column; a table needs the key column and at least one value column, separated by tabs or "
                          "commas");
      for (const auto& c : columns) {
        std::size_t found = 0;
        for (std::size_t k = 1; k < names.size(); ++k)
          if (names[k] == c) found = k;
        if (found == 0) {
          std::string list;
          for (std::size_t k = 1; k < names.size(); ++k) list += (k == 1 ? "" : ", ") + names[k];
          throw FormatError(where + ": no column '" + c + "' (the value columns are: " + list + ")");
        }
        wanted.push_back(found);
      }
      have_header = true;
      continue;
    }
    if (line[line.find_first_not_of(" \t")] == '#') continue;
    auto fields = split_fields(line, tsv, where);
    if (fields.size() != header_fields)
      throw FormatError(where + ": " + std::to_string(fields.size()) + " fields, the header has " +
                        std::to_string(header_fields));
    std::string key = tsv ? fields[0] : trim(fields[0]);
    check_name(key, where, "key (image name)");
    std::vector<double> values;
    values.reserve(wanted.size());
    for (std::size_t k = 0; k < wanted.size(); ++k) {
      const std::string cell = trim(fields[wanted[k]]);
      const auto v = parse_number<double>(cell);
      if (!v)
        throw FormatError(where + ": column '" + columns[k] + "': '" + printable(cell) + "' is not a finite number");
      values.push_back(*v);
    }
    auto [it, inserted] = first_line.emplace(key, line_no);
    if (!inserted)
      throw FormatError(where + ": image '" + printable(key) + "' has a row already (line " +
                        std::to_string(it->second) + ")");
    t.rows_.emplace(std::move(key), std::move(values));
  }
  if (!have_header) throw FormatError(path + ": empty table (no header line)");
  return t;
}

const std::vector<double>* ColumnTable::find(const std::string& key) const {
  auto it = rows_.find(key);
  return it == rows_.end() ? nullptr : &it->second;
}

}  // namespace vpr::cues

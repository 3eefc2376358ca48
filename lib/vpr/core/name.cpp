#include <vpr/core/name.hpp>

#include <cstdint>
#include <cstdio>

#include <vpr/core/error.hpp>

namespace vpr {

namespace {

// Length of the well-formed UTF-8 sequence at text[i], or 0 if none starts there (RFC 3629).
std::size_t utf8_sequence(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<std::uint8_t>(text[k]); };
  const std::uint8_t b0 = byte(i);
  if (b0 < 0x80) return 1;
  std::size_t len = 0;
  std::uint8_t lo = 0x80, hi = 0xBF;  // the allowed range of the second byte
  if (b0 >= 0xC2 && b0 <= 0xDF) {
    len = 2;
  } else if (b0 >= 0xE0 && b0 <= 0xEF) {
    len = 3;
    if (b0 == 0xE0) lo = 0xA0;  // overlong
    if (b0 == 0xED) hi = 0x9F;  // surrogates
  } else if (b0 >= 0xF0 && b0 <= 0xF4) {
    len = 4;
    if (b0 == 0xF0) lo = 0x90;  // overlong
    if (b0 == 0xF4) hi = 0x8F;  // past U+10FFFF
  } else {
    return 0;
  }
  if (i + len > text.size()) return 0;
  if (byte(i + 1) < lo || byte(i + 1) > hi) return 0;
  for (std::size_t k = 2; k < len; ++k)
    if (byte(i + k) < 0x80 || byte(i + k) > 0xBF) return 0;
  return len;
}

}  // namespace

bool is_utf8(std::string_view text) {
  for (std::size_t i = 0; i < text.size();) {
    const std::size_t len = utf8_sequence(text, i);
    if (len == 0) return false;
    i += len;
  }
  return true;
}

std::string name_problem(std::string_view name) {
  if (name.empty()) return "is empty";
  if (name.size() > kMaxNameBytes)
    return "is longer than " + std::to_string(kMaxNameBytes) + " bytes (" + std::to_string(name.size()) + ")";
  if (name.find('\0') != std::string_view::npos) return "contains a NUL byte";
  if (name.find('\t') != std::string_view::npos) return "contains a tab";
  if (name.find_first_of("\r\n") != std::string_view::npos) return "contains a line break (CR or LF)";
  if (!is_utf8(name)) return "is not valid UTF-8";
  return {};
}

void check_name(std::string_view name, const std::string& where, const std::string& what) {
  const std::string problem = name_problem(name);
  if (!problem.empty()) throw FormatError(where + ": " + what + " '" + printable(name) + "' " + problem);
}

std::string printable(std::string_view text, std::size_t max_bytes) {
  std::string out;
  const std::size_t shown = std::min(text.size(), max_bytes);
  for (std::size_t i = 0; i < shown;) {
    const auto b = static_cast<std::uint8_t>(text[i]);
    const std::size_t len = utf8_sequence(text, i);
    if (b == '\\') {
      out += "\\\\";
    } else if (b == '\t') {
      out += "\\t";
    } else if (b == '\r') {
      out += "\\r";
    } else if (b == '\n') {
      out += "\\n";
    } else if (b == 0) {
      out += "\\0";
    } else if (b < 0x20 || b == 0x7F || len == 0 || i + len > shown) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02X", b);
      out += hex;
    } else {
      out.append(text.substr(i, len));
      i += len;
      continue;
    }
    ++i;
  }
  if (shown < text.size()) out += "... (" + std::to_string(text.size()) + " bytes)";
  return out;
}

void UniqueNames::add(const std::string& name, const std::string& where) {
  check_name(name, where);
  const auto [it, fresh] = first_.emplace(name, where);
  if (!fresh)
    throw FormatError(where + ": image name '" + printable(name) + "' was already used (" + it->second +
                      "); names are unique within a descriptor set, because rankings and ground truth name images");
}

}  // namespace vpr

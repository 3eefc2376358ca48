// The one number parser: a whole string as an integer of a given type or as a finite real. Used by
// the spec-string parameter layer and by every text reader (rankings, ground truth, cue tables,
// vocabularies), so that "1e3", " 5", "5x", "-1" for an unsigned field and "nan" read alike
// everywhere.
#pragma once

#include <algorithm>
#include <charconv>
#include <cmath>
#include <concepts>
#include <optional>
#include <string_view>
#include <system_error>

namespace vpr {

// True if `text`, a real that from_chars found out of T's range, is below its smallest magnitude
// (it underflows) rather than above its largest: the decimal exponent of its first non-zero digit
// is negative. from_chars leaves no value then; strtod gives 0.
inline bool underflows(std::string_view text) {
  std::size_t i = text.empty() || text.front() != '-' ? 0 : 1;
  bool seen = false, point = false;
  long long whole_digits = 0, zeros_after_point = 0;
  for (; i < text.size() && text[i] != 'e' && text[i] != 'E'; ++i) {
    const char c = text[i];
    if (c == '.') {
      point = true;
    } else if (!seen && c == '0') {
      if (point) ++zeros_after_point;
    } else if (!seen) {
      seen = true;
      if (!point) whole_digits = 1;
    } else if (!point) {
      ++whole_digits;
    }
  }
  if (!seen) return true;  // all zeros: 0 at any exponent
  // The decimal exponent of the first non-zero digit, before the 'e' part.
  const long long lead = whole_digits > 0 ? whole_digits - 1 : -(zeros_after_point + 1);
  // The exponent, saturated: its sign decides for the huge ones ("1e-99999999999999999999").
  long long exponent = 0;
  if (i < text.size()) {
    std::size_t k = i + 1;
    const bool negative = k < text.size() && text[k] == '-';
    if (k < text.size() && (text[k] == '-' || text[k] == '+')) ++k;
    for (; k < text.size(); ++k) exponent = std::min<long long>(exponent * 10 + (text[k] - '0'), 1'000'000'000);
    if (negative) exponent = -exponent;
  }
  return lead + exponent < 0;
}

// The whole of `text` as a T, or nothing. Integers: decimal digits with a leading '-' only for
// signed T, within T's range. Reals (float, double): decimal or scientific notation
// (`0.5`, `-2`, `1e-3`), finite (no "nan", "inf", nor a value that overflows). A real below T's
// smallest magnitude (`1e-400` for double) reads as 0, the nearest value of T, as strtod, JSON
// parsers and Python read it: it is a number, only too small to tell from 0. No leading or
// trailing white space and no leading '+', for any T.
template <class T>
requires(std::integral<T> && !std::same_as<T, bool>) || std::floating_point<T> std::optional<T> parse_number(
                                                            std::string_view text) {
  if (text.empty() || text.front() == '+') return std::nullopt;
  if constexpr (std::unsigned_integral<T>) {
    if (text.front() == '-') return std::nullopt;
  }
  T value{};
  const char* end = text.data() + text.size();
  std::from_chars_result r{};
  if constexpr (std::floating_point<T>) {
    r = std::from_chars(text.data(), end, value, std::chars_format::general);
  } else {
    r = std::from_chars(text.data(), end, value, 10);
  }
  if constexpr (std::floating_point<T>) {
    if (r.ec == std::errc::result_out_of_range && r.ptr == end && underflows(text)) return T{0};
  }
  if (r.ec != std::errc{} || r.ptr != end) return std::nullopt;
  if constexpr (std::floating_point<T>) {
    if (!std::isfinite(value)) return std::nullopt;
  }
  return value;
}

// Why parse_number<T>(text) gave nothing, for messages: "is not a number", "is not an integer",
// "must not be negative", "is out of range" (e.g. `hbst: leaf=-1: must not be negative`).
template <class T>
requires(std::integral<T> && !std::same_as<T, bool>) || std::floating_point<T> const
    char* number_problem(std::string_view text) {
  if constexpr (std::floating_point<T>) {
    return "is not a finite number";
  } else {
    // A real number (e.g. "2.5") is not an integer; "-3" is negative; "99999999999999999999" is
    // out of range; anything else is not a number at all.
    const auto real = parse_number<double>(text);
    if (!real) return "is not a number";
    if (*real != std::floor(*real)) return "is not an integer";
    if (std::unsigned_integral<T> && !text.empty() && text.front() == '-') return "must not be negative";
    const auto whole = parse_number<long long>(text);
    if (whole || text.find_first_of(".eE") == std::string_view::npos) return "is out of range";
    return "is not an integer";  // "1e3": write integers with digits only
  }
}

}  // namespace vpr

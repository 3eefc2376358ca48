#include <catch2/catch.hpp>

#include <cstdint>
#include <string>

#include <vpr/core/number.hpp>

using vpr::number_problem;
using vpr::parse_number;

TEST_CASE("parse_number: integers are whole decimal strings within the type") {
  CHECK(parse_number<int>("42") == 42);
  CHECK(parse_number<int>("-42") == -42);
  CHECK(parse_number<unsigned>("0") == 0u);
  CHECK(parse_number<std::uint64_t>("18446744073709551615") == UINT64_MAX);
  for (const char* bad : {"", " 1", "1 ", "+1", "1x", "0x10", "1.0", "1e3", "nan", "--1"})
    CHECK_FALSE(parse_number<int>(bad));
  // A negative value never wraps into an unsigned type.
  CHECK_FALSE(parse_number<unsigned>("-1"));
  CHECK_FALSE(parse_number<std::uint64_t>("-1"));
  CHECK_FALSE(parse_number<std::uint64_t>("18446744073709551616"));
  CHECK_FALSE(parse_number<std::uint8_t>("256"));
  CHECK(parse_number<std::uint8_t>("255") == 255);
}

TEST_CASE("parse_number: reals are finite, in decimal or scientific notation") {
  CHECK(parse_number<double>("0.5") == 0.5);
  CHECK(parse_number<double>("-2") == -2.0);
  CHECK(parse_number<double>("1e-3") == 1e-3);
  CHECK(parse_number<float>("0.25") == 0.25f);
  for (const char* bad : {"", "nan", "inf", "-inf", "1e999", "0.5 ", " 0.5", "+1", "0x1p3", "1,5", "."})
    CHECK_FALSE(parse_number<double>(bad));
}

TEST_CASE("parse_number: a real too small for the type reads as 0, one too large is refused") {
  // Below the smallest subnormal (about 4.9e-324 for double, 1.4e-45 for float): 0, as strtod reads it.
  for (const char* tiny : {"1e-400", "-1e-400", "2e-324", "0.000001e-320", "123.5e-99999999999999999999"}) {
    INFO(tiny);
    CHECK(parse_number<double>(tiny) == 0.0);
  }
  CHECK(parse_number<float>("1e-50") == 0.0f);
  CHECK(parse_number<double>("1e-310") == 1e-310);  // a subnormal is kept as it is
  CHECK(parse_number<double>("4.9e-324") > 0.0);
  // Too large is not finite; the same digits with a large positive exponent stay refused.
  for (const char* huge : {"1e999", "-1e400", "1000e306", "0.001e312", "1e99999999999999999999"}) {
    INFO(huge);
    CHECK_FALSE(parse_number<double>(huge));
  }
  CHECK_FALSE(parse_number<float>("1e39"));
  CHECK(parse_number<double>("0.001e310") == 1e307);
  for (const char* bad : {"1e-400x", "1e-", "e-400", "1e-400 "}) CHECK_FALSE(parse_number<double>(bad));
}

TEST_CASE("number_problem names the reason") {
  CHECK(std::string(number_problem<unsigned>("-1")) == "must not be negative");
  CHECK(std::string(number_problem<int>("2.5")) == "is not an integer");
  CHECK(std::string(number_problem<int>("abc")) == "is not a number");
  CHECK(std::string(number_problem<std::uint8_t>("300")) == "is out of range");
  CHECK(std::string(number_problem<int>("99999999999999999999")) == "is out of range");
  CHECK(std::string(number_problem<int>("1e3")) == "is not an integer");
  CHECK(std::string(number_problem<double>("nan")) == "is not a finite number");
}

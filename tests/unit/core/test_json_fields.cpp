#include <catch2/catch.hpp>

#include <chrono>
#include <string>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>

using Catch::Matchers::Contains;
using vpr::json_fields::kMaxDepth;

namespace {

std::string nested(std::size_t depth, const std::string& inner = "") {
  return std::string(depth, '[') + inner + std::string(depth, ']');
}

}  // namespace

TEST_CASE("json parse: nesting up to the limit is read, one level more is refused", "[json]") {
  CHECK(vpr::json_fields::parse(nested(kMaxDepth - 1), "x").is_array());
  const auto at_limit = vpr::json_fields::parse(nested(kMaxDepth, "7"), "x");
  const nlohmann::json* v = &at_limit;
  for (std::size_t i = 0; i < kMaxDepth; ++i) v = &(*v)[0];
  CHECK(*v == 7);
  // Objects count as arrays do.
  std::string objects;
  for (std::size_t i = 0; i < kMaxDepth; ++i) objects += "{\"k\":";
  objects += "1" + std::string(kMaxDepth, '}');
  CHECK(vpr::json_fields::parse(objects, "x").is_object());
  CHECK_THROWS_WITH(vpr::json_fields::parse("[" + objects + "]", "f.tsv: line 3: metadata"),
                    Contains("f.tsv: line 3: metadata: JSON nested deeper than 128 levels (at byte 636"));
  CHECK_THROWS_AS(vpr::json_fields::parse(nested(kMaxDepth + 1), "x"), vpr::FormatError);
  CHECK_THROWS_WITH(vpr::json_fields::parse(nested(kMaxDepth + 1), "h.vprs: header"),
                    Contains("h.vprs: header: JSON nested deeper than 128 levels (at byte 128;"));
}

TEST_CASE("json parse: brackets inside strings do not count", "[json]") {
  const std::string brackets(10000, '[');
  auto j = vpr::json_fields::parse("{\"a\": \"" + brackets + "\", \"b\": \"\\\"[[[\\\\\", \"c\": [1]}", "x");
  CHECK(j["a"].get<std::string>().size() == 10000);
  CHECK(j["b"] == "\"[[[\\");
  CHECK(j["c"] == nlohmann::json::array({1}));
  // An escaped quote does not end the string; the escaped backslash before the last quote does not
  // escape it.
  j = vpr::json_fields::parse(nested(kMaxDepth, "\"\\\"" + brackets + "\\\\\""), "x");
  CHECK(j.is_array());
  // Closing brackets in strings do not lower the depth either.
  CHECK_THROWS_WITH(vpr::json_fields::parse(std::string(kMaxDepth, '[') + "\"" + std::string(200, ']') + "\"," +
                                                nested(1) + std::string(kMaxDepth, ']'),
                                            "x"),
                    Contains("nested deeper than 128 levels"));
}

TEST_CASE("json parse: 1 MB of '[' is refused quickly, without a crash", "[json]") {
  const std::string deep(1 << 20, '[');
  const auto start = std::chrono::steady_clock::now();
  CHECK_THROWS_WITH(vpr::json_fields::parse(deep, "big"), Contains("big: JSON nested deeper than 128 levels"));
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::milliseconds(100));
  // Balanced, as a valid document would be.
  CHECK_THROWS_AS(vpr::json_fields::parse(nested(1 << 19), "big"), vpr::FormatError);
}

TEST_CASE("json parse: syntax errors are nlohmann's, for the caller to word", "[json]") {
  CHECK_THROWS_AS(vpr::json_fields::parse("{\"a\": ", "x"), nlohmann::json::parse_error);
  CHECK_THROWS_AS(vpr::json_fields::parse("", "x"), nlohmann::json::parse_error);
  CHECK_THROWS_AS(vpr::json_fields::parse("[1] [2]", "x"), nlohmann::json::parse_error);
  CHECK(vpr::json_fields::parse(" {\"a\": [1, {\"b\": null}]} ", "x")["a"][1]["b"].is_null());
}

TEST_CASE("json dump_indented: dump(2) down to the levels, compact below", "[json]") {
  const auto j = nlohmann::json::parse(
      R"({"a": 1, "b": [], "c": {}, "d": {"e": [1, {"f": "g\n"}], "h": "i"}, "k\"": [true, null, 2.5]})");
  CHECK(vpr::json_fields::dump_indented(j, 10) == j.dump(2));
  CHECK(vpr::json_fields::dump_indented(j, 0) == j.dump());
  CHECK(vpr::json_fields::dump_indented(nlohmann::json(3), 2) == "3");
  CHECK(vpr::json_fields::dump_indented(j, 2) ==
        "{\n"
        "  \"a\": 1,\n"
        "  \"b\": [],\n"
        "  \"c\": {},\n"
        "  \"d\": {\n"
        "    \"e\": [1,{\"f\":\"g\\n\"}],\n"
        "    \"h\": \"i\"\n"
        "  },\n"
        "  \"k\\\"\": [\n"
        "    true,\n"
        "    null,\n"
        "    2.5\n"
        "  ]\n"
        "}");
  // A value nested 128 levels deep stays within its compact size plus a line.
  const auto deep = vpr::json_fields::parse(nested(kMaxDepth), "x");
  CHECK(deep.dump(2).size() > 30000);
  CHECK(vpr::json_fields::dump_indented(deep, 2).size() < deep.dump().size() + 16);
}

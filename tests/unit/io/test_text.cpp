#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "testdata.hpp"

using namespace vpr;

TEST_CASE("text form round trips losslessly, floats included", "[text]") {
  test::TempDir dir;
  for (std::uint32_t bits : {1u, 64u, 256u, 486u, 512u}) {
    test::SetShape shape;
    shape.base_bits = bits;
    shape.kc_bits = 8;
    shape.kc_weight = 2;
    shape.weighted_bits = 5;
    shape.cue_value_channels = 3;
    auto set = test::random_set(shape);
    // Awkward floats: subnormal, the largest float, negative zero.
    set.images[0].keypoints[0].x = 1.4e-45f;
    set.images[0].keypoints[0].y = 3.4028235e38f;
    set.images[0].keypoints[0].size = -0.0f;
    const std::string path = dir.file("t.jsonl");
    io::write_set(path, io::Encoding::text, set);
    CHECK(io::read_set(path) == set);
  }
}

TEST_CASE("text form is one JSON object per line with short floats", "[text]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 1;
  shape.max_keypoints = 1;
  shape.base_bits = 12;
  auto set = test::random_set(shape);
  set.images[0].keypoints[0] = {0.1f, 2.5f, 31.0f, -1.0f, 0.25f, 3};
  set.images[0].descriptors.row(0)[0] = 0xABC;
  const std::string path = dir.file("t.jsonl");
  io::write_set(path, io::Encoding::text, set);
  const std::string text = test::read_file(path);
  CHECK_THAT(text, Catch::Contains("[[0.1,2.5,31.0,-1.0,0.25,3]]"));
  CHECK_THAT(text, Catch::Contains("\"descriptors\":[\"bc0a\"]"));
  CHECK_THAT(text, Catch::EndsWith("{\"end\":{\"images\":1}}\n"));
  CHECK(std::count(text.begin(), text.end(), '\n') == 3);
}

TEST_CASE("hand-edited text is checked line by line", "[text]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 2;
  shape.max_keypoints = 2;
  shape.base_bits = 16;
  const auto set = test::random_set(shape);
  const std::string path = dir.file("t.jsonl");
  io::write_set(path, io::Encoding::text, set);
  std::string text = test::read_file(path);
  const std::string bad = dir.file("bad.jsonl");

  auto lines = [&] {
    std::vector<std::string> out;
    std::size_t at = 0;
    while (at < text.size()) {
      const auto nl = text.find('\n', at);
      out.push_back(text.substr(at, nl - at));
      at = nl + 1;
    }
    return out;
  }();
  auto join = [](const std::vector<std::string>& ls) {
    std::string s;
    for (const auto& l : ls) s += l + "\n";
    return s;
  };

  SECTION("no end line is truncation") {
    auto ls = lines;
    ls.pop_back();
    test::write_file(bad, join(ls));
    CHECK_THROWS_AS(io::read_set(bad), TruncatedError);
  }
  SECTION("wrong count in the end line") {
    auto ls = lines;
    ls.back() = R"({"end":{"images":5}})";
    test::write_file(bad, join(ls));
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("line 4") && Catch::Contains("counts 5"));
  }
  SECTION("a hex digit too many names line and keypoint") {
    auto j = nlohmann::json::parse(lines[1]);
    j["descriptors"][0] = j["descriptors"][0].get<std::string>() + "00";
    auto ls = lines;
    ls[1] = j.dump();
    test::write_file(bad, join(ls));
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("line 2") && Catch::Contains("descriptors[0]"));
  }
  SECTION("a preamble of the wrong shape is a format error, not a JSON library exception") {
    for (const char* pre : {R"({"vpr":1,"encoding":"text"})", R"({"vpr":"descriptor-set","encoding":["text"]})"}) {
      auto ls = lines;
      ls[0] = pre;
      test::write_file(bad, join(ls));
      CHECK_THROWS_WITH(io::read_set(bad),
                        Catch::Contains("line 1") && Catch::Contains("not a descriptor-set text preamble"));
    }
  }
  SECTION("invalid JSON") {
    auto ls = lines;
    ls[2] = "{\"id\": 1,";
    test::write_file(bad, join(ls));
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("line 3") && Catch::Contains("invalid JSON"));
  }
  SECTION("a file cut inside its last line is truncated, not invalid JSON") {
    const std::string whole = join(lines);
    test::write_file(bad, whole.substr(0, whole.find('\n', whole.find('\n') + 1) + 20));
    CHECK_THROWS_AS(io::read_set(bad), TruncatedError);
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("truncated") && Catch::Contains("line 3"));
  }
  SECTION("a newer major version is refused") {
    auto j = nlohmann::json::parse(lines[0]);
    j["version"] = "3.0";
    auto ls = lines;
    ls[0] = j.dump();
    test::write_file(bad, join(ls));
    CHECK_THROWS_AS(io::read_set(bad), VersionError);
  }
  SECTION("blank lines and upper-case hex are accepted") {
    auto ls = lines;
    auto j = nlohmann::json::parse(ls[1]);
    std::string hex = j["descriptors"][0];
    for (auto& c : hex) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
    j["descriptors"][0] = hex;
    ls[1] = j.dump();
    ls.insert(ls.begin() + 1, "   ");
    test::write_file(bad, "\n" + join(ls));
    CHECK(io::read_set(bad) == set);
  }
}

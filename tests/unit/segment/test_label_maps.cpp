// The label-map folder (formats/classes.md): map paths, the cue that reads them, and classes.json,
// written and read with every rule checked; the examples in formats/examples/classes.
#include <catch2/catch.hpp>

#include <filesystem>

#include <vpr/core/error.hpp>
#include <vpr/segment/label_maps.hpp>

#include "testdata.hpp"

using namespace vpr;
using namespace vpr::segment;
using Catch::Matchers::Contains;

namespace {

const std::string kExamples = std::string(VPR_SOURCE_DIR) + "/formats/examples/classes/";

LabelMaps sample() {
  LabelMaps m;
  m.classes = 3;
  m.names = {"a", "b", "c"};
  m.labeller = "builtin";
  m.parameters = {{"classes", 3}};
  m.pattern = map_pattern("out/labels");
  m.cue = label_cue(3, "out/labels");
  m.images = 2;
  m.skipped = {{"q/bad.jpg", "q/bad.jpg: not a readable image"}};
  m.history = {
      {"vpr-segment", "0.1.0", {"vpr-segment", "-o", "out/labels"}, "2026-12-18T10:00:00Z", nlohmann::json::object()}};
  return m;
}

}  // namespace

TEST_CASE("label maps: the path of each image's map is DIR/{dir}/{stem}.png", "[segment][classes]") {
  CHECK(map_pattern("labels") == "labels/{dir}/{stem}.png");
  CHECK(map_path("labels", "query/0000007.jpg") == "labels/query/0000007.png");
  CHECK(map_path("labels", "a.jpg") == "labels/./a.png");
  CHECK(map_path("labels", "x/y/a.b.jpg") == "labels/x/y/a.b.png");  // the last extension only
  CHECK(map_path("labels", "/data/q/1.jpg") == "labels//data/q/1.png");
  CHECK(label_cue(12, "labels") == "label:12,map=labels/{dir}/{stem}.png");
  CHECK(map_paths("d", {"q/1.jpg", "q/2.jpg", "r/1.jpg"}) ==
        std::vector<std::string>{"d/q/1.png", "d/q/2.png", "d/r/1.png"});
  CHECK_THROWS_AS(map_paths("d", {"../q/1.jpg"}), UsageError);
  CHECK_THROWS_WITH(map_paths("d", {"q/../../1.jpg"}), Contains("'..'") && Contains("outside d"));
  CHECK_THROWS_WITH(map_paths("d", {"a/x.jpg", "b/y.jpg", "a/x.png"}),
                    Contains("'a/x.jpg' and 'a/x.png' would both get the map d/a/x.png"));
}

TEST_CASE("classes.json: written and read back, every rule checked", "[segment][classes]") {
  const LabelMaps m = sample();
  const nlohmann::json j = to_json(m);
  CHECK(j["format"] == "vpr-classes");
  CHECK(j["version"] == "1.0");
  CHECK(j["cue"] == "label:3,map=out/labels/{dir}/{stem}.png");
  CHECK_FALSE(j["history"][0].contains("details"));  // the entries carry none
  CHECK(j["skipped"][0] == nlohmann::json({{"name", "q/bad.jpg"}, {"error", "q/bad.jpg: not a readable image"}}));
  const std::string text = classes_text(m);
  CHECK(text == j.dump(2) + "\n");

  test::TempDir dir;
  test::write_file(dir.file("classes.json"), text);
  const LabelMaps back = read_classes(dir.file("classes.json"));
  CHECK(back.classes == 3);
  CHECK(back.names == m.names);
  CHECK(back.labeller == "builtin");
  CHECK(back.parameters == m.parameters);
  CHECK(back.pattern == m.pattern);
  CHECK(back.cue == m.cue);
  CHECK(back.images == 2);
  CHECK(back.skipped == m.skipped);
  CHECK(back.history == m.history);
  CHECK(classes_text(back) == text);  // byte-identical again

  LabelMaps none = m;
  none.history.clear();
  CHECK_FALSE(to_json(none).contains("history"));  // --no-history

  auto broken = [&](auto change) {
    LabelMaps b = m;
    change(b);
    return b;
  };
  CHECK_THROWS_WITH(to_json(broken([](LabelMaps& b) { b.names.pop_back(); })),
                    Contains("names: 2 names for 3 classes"));
  CHECK_THROWS_WITH(to_json(broken([](LabelMaps& b) { b.classes = 300; })), Contains("classes: 300 is not in 2..256"));
  CHECK_THROWS_WITH(to_json(broken([](LabelMaps& b) { b.cue = label_cue(3, "elsewhere"); })), Contains("cue:"));
  CHECK_THROWS_WITH(to_json(broken([](LabelMaps& b) { b.images = 0; })), Contains("images: 0"));
  CHECK_THROWS_WITH(to_json(broken([](LabelMaps& b) { b.labeller.clear(); })), Contains("labeller: empty"));
  CHECK_THROWS_AS(read_classes(dir.file("missing.json")), IoError);
}

TEST_CASE("classes.json: every valid example reads, every invalid one fails as EXPECTED.tsv says",
          "[segment][classes]") {
  std::size_t valid = 0;
  for (const auto& e : std::filesystem::directory_iterator(kExamples + "valid")) {
    INFO(e.path());
    const LabelMaps m = read_classes(e.path().string());
    CHECK(m.classes == 4);
    CHECK(m.images >= 2);
    ++valid;
  }
  CHECK(valid == 4);
  std::size_t invalid = 0;
  for (const auto& [file, kind, message] : test::expected_failures(kExamples + "invalid/EXPECTED.tsv")) {
    INFO(file);
    const std::string path = kExamples + "invalid/" + file;
    try {
      read_classes(path);
      FAIL("read without an error");
    } catch (const VersionError& e) {
      CHECK(kind == "version");
      CHECK_THAT(e.what(), Contains(path) && Contains(message));
    } catch (const FormatError& e) {
      CHECK(kind == "format");
      CHECK_THAT(e.what(), Contains(path) && Contains(message));
    }
    ++invalid;
  }
  CHECK(invalid == 11);
}

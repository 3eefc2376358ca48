#include <catch2/catch.hpp>

#include <cmath>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>

#include "testdata.hpp"

using namespace vpr;

TEST_CASE("the header JSON round trips", "[model]") {
  test::SetShape shape;
  shape.kc_bits = 16;
  shape.kc_weight = 16;
  shape.weighted_bits = 12;
  shape.cue_value_channels = 2;
  const auto set = test::random_set(shape);
  const Header& h = set.header;
  CHECK(h.descriptor_bits == 256 + 16 * 16);
  CHECK(h.augmented_bits() == 256 + 256 + 4 * 12);
  const Header back = header_from_json(to_json(h), "test");
  CHECK(back == h);
  CHECK(back.same_layout(h));
  CHECK_THAT(h.layout_string(), Catch::Contains("kc:9x9,weight=16") && Catch::Contains("512 stored bits"));
}

TEST_CASE("inconsistent headers are rejected with the field named", "[model]") {
  Header h;
  h.descriptor = "orb";
  h.descriptor_bits = 256;
  h.base_bits = 256;
  CHECK_NOTHROW(validate(h, "f"));

  SECTION("empty type") {
    h.descriptor.clear();
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("descriptor.type"));
  }
  SECTION("zero width") {
    h.descriptor_bits = 0;
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("descriptor.bits"));
  }
  SECTION("absurd width") {
    h.descriptor_bits = 1u << 30;
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("exceeds"));
  }
  SECTION("appended bits not covered by a cue") {
    h.descriptor_bits = 272;
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("appended cues"));
  }
  SECTION("overlapping cues") {
    h.descriptor_bits = 256 + 32;
    h.cues.push_back({"kc", "kc:9x9", 16, 1, "append", 256, {}});
    h.cues.push_back({"kd", "kd", 16, 1, "append", 260, {}});
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("gap or overlap"));
  }
  SECTION("weighted cue outside the cue bits") {
    h.cues.push_back({"label", "label:12", 12, 8, "weighted", 0, {}});
    h.cue_bits = 8;
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("weighted cues"));
  }
  SECTION("unknown mode") {
    h.descriptor_bits = 272;
    h.cues.push_back({"kc", "kc:9x9", 16, 1, "sideways", 256, {}});
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("cues[0].mode"));
  }
  SECTION("duplicate cue") {
    h.descriptor_bits = 288;
    h.cues.push_back({"kc", "kc:9x9", 16, 1, "append", 256, {}});
    h.cues.push_back({"kc", "kc:9x9", 16, 1, "append", 272, {}});
    CHECK_THROWS_WITH(validate(h, "f"), Catch::Contains("appears twice"));
  }
}

TEST_CASE("header JSON errors name the field", "[model]") {
  nlohmann::json j = to_json(test::random_set({}).header);
  SECTION("missing key") {
    j.erase("cues");
    CHECK_THROWS_WITH(header_from_json(j, "db.vprs"), Catch::Contains("db.vprs") && Catch::Contains("cues: missing"));
  }
  SECTION("wrong type") {
    j["descriptor"]["bits"] = "many";
    CHECK_THROWS_WITH(header_from_json(j, "x"), Catch::Contains("descriptor.bits"));
  }
  SECTION("negative") {
    j["cue_bits"] = -3;
    CHECK_THROWS_WITH(header_from_json(j, "x"), Catch::Contains("cue_bits"));
  }
  SECTION("unknown keys are ignored") {
    j["added_in_a_later_minor"] = 42;
    CHECK_NOTHROW(header_from_json(j, "x"));
  }
}

TEST_CASE("format versions", "[model]") {
  CHECK_NOTHROW(check_readable_version({1, 0}, "f"));
  CHECK_NOTHROW(check_readable_version({1, 7}, "f"));
  CHECK_THROWS_AS(check_readable_version({2, 0}, "f"), VersionError);
  CHECK_THROWS_WITH(check_readable_version({2, 1}, "db"), Catch::Contains("2.1") && Catch::Contains("1.1"));
  CHECK_THROWS_AS(check_readable_version({0, 9}, "f"), VersionError);
}

TEST_CASE("format version strings", "[model]") {
  CHECK(parse_format_version("1.0") == FormatVersion{1, 0});
  CHECK(parse_format_version("12.345") == FormatVersion{12, 345});
  for (const char* bad : {"", "1", "1.", ".0", "1.0.0", "-1.0", "1.-0", "+1.0", "1 .0", "70000.0", "a.b"}) {
    INFO("'" << bad << "'");
    CHECK_FALSE(parse_format_version(bad).has_value());
  }
}

TEST_CASE("a provenance entry has one JSON form, with details or without", "[model]") {
  ProvenanceEntry e{"vpr-test", "0.1.0", {"vpr-test", "-x", "\xc3\xa9"}, "2026-12-18T10:00:00Z", {{"images", 3}}};
  const nlohmann::json j = to_json(e);
  CHECK(j.size() == 5);
  CHECK(j["argv"].size() == 3);
  CHECK(j["details"]["images"] == 3);
  CHECK(provenance_from_json(j, "f", "history[0]") == e);
  CHECK(to_json(e, Details::kIfAny) == j);  // details kept when there are any
  e.details = nlohmann::json::object();
  const nlohmann::json bare = to_json(e, Details::kIfAny);
  CHECK_FALSE(bare.contains("details"));
  CHECK(to_json(e).contains("details"));
  CHECK(provenance_from_json(bare, "f", "history[0]") == e);  // absent details read as empty
  // A header writes its entries through the same function.
  Header h;
  h.descriptor = "orb";
  h.descriptor_bits = h.base_bits = 256;
  h.history.push_back(e);
  CHECK(to_json(h)["history"][0] == to_json(e));
  nlohmann::json broken = bare;
  broken["argv"] = {"a", 1};
  CHECK_THROWS_WITH(provenance_from_json(broken, "f", "history[2]"),
                    Catch::Contains("f: history[2].argv[1]: expected a string"));
  CHECK_THROWS_WITH(provenance_from_json(nlohmann::json::array(), "f", "history[0]"),
                    Catch::Contains("f: history[0]: expected an object"));
}

TEST_CASE("records are checked against the header", "[model]") {
  test::SetShape shape;
  shape.cue_value_channels = 1;
  shape.weighted_bits = 10;
  auto set = test::random_set(shape);
  const Header& h = set.header;
  ImageRecord r = set.images[0];
  REQUIRE(r.size() > 0);
  CHECK_NOTHROW(validate(r, h, "rec"));
  SECTION("row count") {
    r.keypoints.pop_back();
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("descriptors"));
  }
  SECTION("cue value count") {
    r.cue_values.push_back(1);
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("cue_values"));
  }
  SECTION("non-finite keypoint") {
    r.keypoints[1].response = std::nanf("");
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("keypoints[1]"));
  }
  SECTION("tab, line break or NUL in name") {
    for (const std::string& bad_name : {std::string("a\tb"), std::string("a\nb"), std::string("a\0b", 3)}) {
      r.name = bad_name;
      CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("name"));
    }
    // Names are UTF-8 of at most 4 KiB (core/name.hpp): every encoding refuses them on reading.
    r.name = "a\xFF.png";
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("rec: name: 'a\\xFF.png' is not valid UTF-8"));
    r.name = std::string(5000, 'n');
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("is longer than 4096 bytes"));
  }
  SECTION("wrong width") {
    r.descriptors = BitMatrix(128, r.size());
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("width 128"));
  }
  SECTION("cue bits missing") {
    r.cue_bits.clear();
    CHECK_THROWS_WITH(validate(r, h, "rec"), Catch::Contains("cue_bits"));
  }
}

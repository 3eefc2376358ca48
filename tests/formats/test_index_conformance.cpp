// The index file format (formats/index.md) against an independent writer: every file in
// formats/examples/index/valid/ (written by formats/examples/make_index_examples.py from the spec
// alone) loads and holds what valid/EXPECTED.json says, and its queries return exactly the counts the
// generator computed by brute force in Python; every file in formats/examples/index/invalid/ is
// rejected with the error kind and message named in invalid/EXPECTED.tsv.
#include <catch2/catch.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/bits.hpp>
#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/index_file.hpp>

#include "testdata.hpp"

using namespace vpr;
namespace fs = std::filesystem;

namespace {

const fs::path kExamples = fs::path(VPR_SOURCE_DIR) / "formats" / "examples" / "index";

nlohmann::json expected_valid() {
  std::ifstream in(kExamples / "valid" / "EXPECTED.json");
  REQUIRE(in);
  return nlohmann::json::parse(in).at("files");
}

// A query record of the loaded layout from EXPECTED.json's hex strings (file byte order).
ImageRecord query_record(const Header& header, const nlohmann::json& q) {
  ImageRecord r = ImageRecord::empty_for(header);
  r.name = "query";
  const auto& descriptors = q.at("descriptors");
  const auto& cues = q.at("cue_bits");
  for (std::size_t i = 0; i < descriptors.size(); ++i) {
    const std::vector<std::uint8_t> d = from_hex(descriptors[i].get<std::string>(), "query descriptor");
    REQUIRE(d.size() == r.descriptors.row_bytes());
    r.descriptors.push_back_bytes(d);
    r.keypoints.emplace_back();
    if (header.cue_bits > 0) {
      REQUIRE(cues.size() == descriptors.size());
      const std::vector<std::uint8_t> c = from_hex(cues[i].get<std::string>(), "query cue bits");
      REQUIRE(c.size() == r.cue_bits.row_bytes());
      r.cue_bits.push_back_bytes(c);
    }
    r.cue_values.resize(r.cue_values.size() + header.cue_values.size(), 0.0F);
  }
  validate(r, header, "query");
  return r;
}

}  // namespace

TEST_CASE("every valid index example loads and holds what the generator put in", "[conformance][index]") {
  const nlohmann::json expected = expected_valid();
  std::set<std::string> seen;
  for (const auto& entry : fs::directory_iterator(kExamples / "valid")) {
    const std::string file = entry.path().filename().string();
    if (file == "EXPECTED.json") continue;
    INFO(file);
    seen.insert(file);
    REQUIRE(expected.contains(file));
    const nlohmann::json& e = expected.at(file);

    const search::LoadedIndex loaded = search::load_index(entry.path().string());
    REQUIRE(loaded.index);
    const search::Index& index = *loaded.index;
    CHECK(loaded.version.str() == e.at("version").get<std::string>());
    CHECK(index.method() == e.at("method").get<std::string>());
    CHECK(loaded.info.at("method") == e.at("method"));
    CHECK(index.spec() == e.at("spec").get<std::string>());

    // The layout, with its history (provenance) kept in the loaded header, not in the index's layout.
    const nlohmann::json& lay = e.at("layout");
    CHECK(loaded.header.descriptor == lay.at("type").get<std::string>());
    CHECK(loaded.header.descriptor_bits == lay.at("bits").get<std::uint32_t>());
    CHECK(loaded.header.base_bits == lay.at("base_bits").get<std::uint32_t>());
    CHECK(loaded.header.cue_bits == lay.at("cue_bits").get<std::uint32_t>());
    std::vector<std::string> cue_names;
    for (const CueLayout& c : loaded.header.cues) cue_names.push_back(c.name);
    CHECK(cue_names == lay.at("cues").get<std::vector<std::string>>());
    CHECK(index.metric().row_words() == lay.at("row_words").get<std::size_t>());
    CHECK(index.layout().same_layout(loaded.header));
    std::vector<std::string> programs;
    for (const ProvenanceEntry& h : loaded.header.history) programs.push_back(h.program);
    CHECK(programs == e.at("history_programs").get<std::vector<std::string>>());
    // The shard (sec. 2.1): the header's, or 0 of 1 with the table's digest for files without one.
    if (e.contains("shard")) CHECK(loaded.shard.to_json() == e.at("shard"));

    // The image table.
    const auto& images = e.at("images");
    REQUIRE(index.images().size() == images.size());
    for (std::size_t p = 0; p < images.size(); ++p) {
      const search::ImageInfo& got = index.images()[p];
      INFO("image " << p);
      CHECK(got.id == images[p].at("id").get<std::uint64_t>());
      CHECK(got.name == images[p].at("name").get<std::string>());
      CHECK(got.width == images[p].at("width").get<std::uint32_t>());
      CHECK(got.height == images[p].at("height").get<std::uint32_t>());
      CHECK(got.descriptors == images[p].at("descriptors").get<std::uint32_t>());
    }
    CHECK(index.descriptors() == e.at("descriptors").get<std::uint64_t>());
    CHECK(loaded.info.at("images").get<std::uint64_t>() == images.size());
    CHECK(loaded.info.at("descriptors").get<std::uint64_t>() == index.descriptors());

    // The queries: exactly the per-image match counts computed in Python.
    std::size_t k = 0;
    for (const nlohmann::json& q : e.at("queries")) {
      INFO("query " << k++ << " (score " << q.at("score").get<std::string>() << ", threshold "
                    << q.at("threshold").get<std::uint32_t>() << ")");
      const ImageRecord record = query_record(loaded.header, q);
      search::QueryOptions options;
      options.threshold = q.at("threshold").get<std::uint32_t>();
      options.score = q.at("score").get<std::string>();
      std::vector<search::Hit> hits = index.query(record, options);
      search::rank_hits(hits, 0);
      for (std::size_t i = 1; i < hits.size(); ++i) {
        CHECK(hits[i - 1].score >= hits[i].score);
        if (hits[i - 1].score == hits[i].score) CHECK(hits[i - 1].image < hits[i].image);
      }
      // image -> matches, as one count per image position (0 = no hit) so that a failure prints it.
      std::map<std::uint32_t, std::uint32_t> got;
      for (const search::Hit& h : hits) {
        CHECK(got.count(h.image) == 0);
        got[h.image] = h.matches;
        CHECK(h.matches > 0);
        CHECK(h.score == Approx(static_cast<double>(h.matches) / static_cast<double>(record.size())));
      }
      const auto want = q.at("counts").get<std::vector<std::uint32_t>>();
      REQUIRE(want.size() == images.size());
      std::vector<std::uint32_t> counts(images.size(), 0);
      for (const auto& [image, matches] : got) {
        REQUIRE(image < counts.size());
        counts[image] = matches;
      }
      CHECK(counts == want);
    }
  }
  // Nothing in EXPECTED.json is missing from the folder, and there is one of each kind of example.
  for (const auto& [file, e] : expected.items()) CHECK(seen.count(file) == 1);
  CHECK(seen.size() >= 4);
}

TEST_CASE("every invalid index example is rejected with the expected error", "[conformance][index]") {
  std::set<std::string> listed;
  for (const auto& [file, kind, message] : test::expected_failures((kExamples / "invalid" / "EXPECTED.tsv").string())) {
    REQUIRE((kind == "truncated" || kind == "version" || kind == "format"));
    CHECK(listed.insert(file).second);
    const std::string path = (kExamples / "invalid" / file).string();
    INFO(file << " should fail (" << kind << "): " << message);
    const auto start = std::chrono::steady_clock::now();
    try {
      search::load_index(path);
      FAIL("loaded without an error");
    } catch (const TruncatedError& e) {
      CHECK(kind == "truncated");
      CHECK_THAT(e.what(), Catch::Contains(message));
      CHECK_THAT(e.what(), Catch::Contains(file));
    } catch (const VersionError& e) {
      CHECK(kind == "version");
      CHECK_THAT(e.what(), Catch::Contains(message));
      CHECK_THAT(e.what(), Catch::Contains(file));
    } catch (const FormatError& e) {
      CHECK(kind == "format");
      CHECK_THAT(e.what(), Catch::Contains(message));
      CHECK_THAT(e.what(), Catch::Contains(file));
    } catch (const std::exception& e) {
      FAIL_CHECK("not a FormatError: " << e.what());
    }
    // Huge declared counts in tiny files fail at once, without allocating what they declare.
    CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(5));
  }
  // Nothing in the folder escapes the table.
  for (const auto& entry : fs::directory_iterator(kExamples / "invalid")) {
    const std::string name = entry.path().filename().string();
    if (name != "EXPECTED.tsv") CHECK(listed.count(name) == 1);
  }
  CHECK(listed.size() >= 25);
}

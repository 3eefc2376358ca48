// Every file in formats/examples/valid/ reads (and equals its .jsonl twin, written independently by
// formats/examples/make_examples.py); every file in formats/examples/invalid/ fails with the error
// kind and message named in invalid/EXPECTED.tsv.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "testdata.hpp"

using namespace vpr;
namespace fs = std::filesystem;

namespace {
const fs::path kExamples = fs::path(VPR_SOURCE_DIR) / "formats" / "examples";
}

TEST_CASE("every valid example reads and equals its text twin", "[conformance]") {
  std::size_t checked = 0;
  for (const auto& entry : fs::directory_iterator(kExamples / "valid")) {
    const fs::path p = entry.path();
    INFO(p.string());
    const auto set = io::read_set(p.string());
    CHECK_FALSE(set.header.descriptor.empty());
    if (p.extension() != ".jsonl") {
      fs::path twin = p;
      twin.replace_extension(".jsonl");
      REQUIRE(fs::exists(twin));
      CHECK(io::read_set(twin.string()) == set);
    }
    ++checked;
  }
  CHECK(checked >= 10);
}

TEST_CASE("the valid examples hold what the generator put in", "[conformance]") {
  const auto orb = io::read_set((kExamples / "valid" / "orb256.vprs").string());
  CHECK(orb.header.descriptor == "orb");
  CHECK(orb.header.descriptor_bits == 256);
  REQUIRE(orb.images.size() == 3);
  CHECK(orb.images[0].size() == 5);
  CHECK(orb.images[1].size() == 0);
  CHECK(orb.images[2].name == "images/0002.png");

  const auto cues = io::read_set((kExamples / "valid" / "cues.h5").string());
  CHECK(cues.header.descriptor_bits == 288);
  CHECK(cues.header.augmented_bits() == 288 + 8 * 12);
  CHECK(cues.header.cue_values == std::vector<std::string>{"label", "depth"});
  CHECK(cues.images[0].cue_bits.rows() == 3);

  const auto akaze = io::read_set((kExamples / "valid" / "akaze486.vprs").string());
  CHECK(akaze.images[0].descriptors.row_bytes() == 61);
}

TEST_CASE("every invalid example is rejected with the expected error", "[conformance]") {
  std::set<std::string> listed;
  for (const auto& [file, kind, message] : test::expected_failures((kExamples / "invalid" / "EXPECTED.tsv").string())) {
    listed.insert(file);
    const std::string path = (kExamples / "invalid" / file).string();
    INFO(file << " should fail (" << kind << "): " << message);
    try {
      io::read_set(path);
      FAIL("read without an error");
    } catch (const TruncatedError& e) {
      CHECK((kind == "truncated" || kind == "format"));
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
    }
  }
  // Nothing in the folder escapes the table.
  for (const auto& entry : fs::directory_iterator(kExamples / "invalid")) {
    const std::string name = entry.path().filename().string();
    if (name != "EXPECTED.tsv") CHECK(listed.count(name) == 1);
  }
  CHECK(listed.size() >= 20);
}

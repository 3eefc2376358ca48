// The index framework: spec strings, thresholds, ranking order, the index file (formats/index.md).
#include <catch2/catch.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include <vpr/core/error.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include "../memory_probe.hpp"
#include "testdata.hpp"

using namespace vpr;
using vpr::search::Hit;

TEST_CASE("search: threshold from ratio follows the paper's floor-and-strict-less rule", "[search]") {
  CHECK(search::threshold_from_ratio(0.1, 256) == 24);  // tau 25.6 -> d < 25
  CHECK(search::threshold_from_ratio(0.1, 272) == 26);  // BRIEF-256 + 16 cue bits: tau 27.2 -> d < 27
  CHECK(search::threshold_from_ratio(0.1, 270) == 26);  // tau exactly 27 -> d < 27
  CHECK(search::threshold_from_ratio(0.1, 512) == 50);
  CHECK(search::threshold_from_ratio(0.0, 256) == 0);
  CHECK(search::threshold_from_ratio(1.0, 64) == 63);
  CHECK_THROWS_AS(search::threshold_from_ratio(-0.1, 256), UsageError);
  CHECK_THROWS_AS(search::threshold_from_ratio(1.5, 256), UsageError);
}

TEST_CASE("search: one seed reaches a spec's seed parameter left at 0, in 0..2^53-1", "[search]") {
  const std::uint64_t max = (std::uint64_t{1} << 53) - 1;
  CHECK(search::parse_method_spec("lsh", "--method", 7).second["seed"] == 7);
  CHECK(search::parse_method_spec("lsh:seed=3", "--method", 7).second["seed"] == 3);  // the spec's own wins
  CHECK(search::parse_method_spec("lsh", "--method", max).second["seed"] == max);
  CHECK(search::parse_method_spec("bf", "--method", 7).second == nlohmann::json::object());  // no seed parameter
  const auto set = test::random_set({});
  CHECK(search::create_index("lsh", set.header, 9)->params()["seed"] == 9);
  // Above 2^53-1 a seed would lose digits in JSON readers: refused, not masked to another seed.
  for (const std::uint64_t bad : {max + 1, ~std::uint64_t{0}}) {
    CHECK_THROWS_AS(search::parse_method_spec("lsh", "method", bad), UsageError);
    try {
      search::create_index("bf", set.header, bad, "method");
      FAIL("no error");
    } catch (const UsageError& e) {
      CHECK_THAT(e.what(), Catch::Contains("method 'bf'") && Catch::Contains("2^53-1"));
    }
  }
}

TEST_CASE("search: method specs are parsed, completed and checked", "[search]") {
  auto [bf, bf_params] = search::parse_method_spec("bf", "--method");
  CHECK(bf->name == "bf");
  CHECK(bf_params == nlohmann::json::object());
  auto [hbst, params] = search::parse_method_spec("hbst:leaf=10", "--method");
  CHECK(hbst->name == "hbst");
  CHECK(params["leaf"] == 10);
  CHECK(params["delta"] == 0.1);
  for (const char* bad : {"nope", "bf:x=1", "bf:fast", "hbst:leaf=0", "hbst:leaf=1.5", "hbst:leaf=abc", "hbst:delta=0",
                          "hbst:delta=0.6", "hbst:delta=nan", "hbst:leaf=10,leaf=11", "hbst:size=3"})
    CHECK_THROWS_AS(search::parse_method_spec(bad, "--method"), UsageError);
  try {
    search::parse_method_spec("hbst:size=3", "--method");
  } catch (const UsageError& e) {
    CHECK_THAT(e.what(), Catch::Contains("size") && Catch::Contains("leaf") && Catch::Contains("delta"));
  }
  const auto set = test::random_set({});
  CHECK(search::create_index("hbst:leaf=7", set.header)->spec() == "hbst:delta=0.1,leaf=7");
  CHECK(search::create_index("bf", set.header)->spec() == "bf");
  CHECK_THAT(search::methods_help(), Catch::Contains("bf") && Catch::Contains("hbst:leaf=50,delta=0.1"));
}

TEST_CASE("search: hits rank by score, ties by image position", "[search]") {
  std::vector<Hit> hits{{3, 0.5, 5}, {1, 0.25, 2}, {2, 0.5, 5}, {0, 0.75, 7}};
  search::rank_hits(hits, 0);
  REQUIRE(hits.size() == 4);
  CHECK(hits[0].image == 0);
  CHECK(hits[1].image == 2);
  CHECK(hits[2].image == 3);
  CHECK(hits[3].image == 1);
  std::vector<Hit> top{{3, 0.5, 5}, {1, 0.25, 2}, {2, 0.5, 5}, {0, 0.75, 7}};
  search::rank_hits(top, 2);
  REQUIRE(top.size() == 2);
  CHECK(top[0].image == 0);
  CHECK(top[1].image == 2);
}

namespace {

struct Built {
  DescriptorSet set;
  std::unique_ptr<search::Index> index;
};

Built build(const std::string& spec, const test::SetShape& shape) {
  Built b{test::random_set(shape), nullptr};
  b.index = search::create_index(spec, b.set.header);
  for (const auto& r : b.set.images) b.index->add(r);
  b.index->train();
  return b;
}

std::vector<Hit> ranked(const search::Index& index, const ImageRecord& q, std::uint32_t threshold,
                        const std::string& score = "", unsigned threads = 1) {
  search::QueryOptions o;
  o.threshold = threshold;
  o.score = score;
  o.threads = threads;
  auto hits = index.query(q, o);
  search::rank_hits(hits, 0);
  return hits;
}

}  // namespace

TEST_CASE("search: index files round-trip and reject damage", "[search][index-file]") {
  test::TempDir dir;
  for (const char* spec : {"bf", "hbst:leaf=4"}) {
    for (const test::SetShape shape :
         {test::SetShape{256, 0, 0, 0, 0, 6, 30, 3}, test::SetShape{200, 9, 2, 12, 1, 5, 25, 4}}) {
      INFO(spec << " base " << shape.base_bits);
      Built b = build(spec, shape);
      const std::string path = dir.file("db.vpri");
      search::save_index(*b.index, b.set.header, 1.5, path);
      const auto loaded = search::load_index(path);
      CHECK(loaded.index->method() == b.index->method());
      CHECK(loaded.index->spec() == b.index->spec());
      CHECK(loaded.index->images() == b.index->images());
      CHECK(loaded.index->descriptors() == b.index->descriptors());
      CHECK(loaded.header == b.set.header);
      CHECK(loaded.info["build_seconds"] == 1.5);
      CHECK(loaded.index->stats() == b.index->stats());
      for (const auto& q : b.set.images) CHECK(ranked(*loaded.index, q, 40) == ranked(*b.index, q, 40));

      const std::string bytes = test::read_file(path);
      // Cut anywhere: never accepted.
      for (std::size_t cut : {std::size_t{0}, std::size_t{5}, std::size_t{15}, std::size_t{40}, bytes.size() / 2,
                              bytes.size() - 17, bytes.size() - 1}) {
        test::write_file(path, bytes.substr(0, cut));
        CHECK_THROWS_AS(search::load_index(path), FormatError);
      }
      // A flipped byte in the payload: the checksum (or a structural check) catches it.
      for (std::size_t at : {bytes.size() - 30, bytes.size() - 100, bytes.size() / 2 + 3}) {
        std::string bad = bytes;
        bad[at] = static_cast<char>(bad[at] ^ 0x10);
        test::write_file(path, bad);
        CHECK_THROWS_AS(search::load_index(path), FormatError);
      }
      test::write_file(path, bytes + "x");
      CHECK_THROWS_WITH(search::load_index(path), Catch::Contains("after the end record"));
      std::string newer = bytes;
      newer[8] = 2;  // major version 2
      test::write_file(path, newer);
      CHECK_THROWS_AS(search::load_index(path), VersionError);
      test::write_file(path, "\x89VPRDS\r\n rest");
      CHECK_THROWS_WITH(search::load_index(path), Catch::Contains("not an index file"));
    }
  }
}

TEST_CASE("search: a query layout that differs from the index's is refused naming both", "[search]") {
  Built b = build("bf", {256, 0, 0, 0, 0, 2, 5, 1});
  const auto other = test::random_set({256, 9, 1, 0, 0, 1, 5, 2});
  try {
    b.index->check_layout(other.header, "queries.vprs");
    FAIL("accepted a different layout");
  } catch (const FormatError& e) {
    CHECK_THAT(e.what(), Catch::Contains("queries.vprs") && Catch::Contains(other.header.layout_string()) &&
                             Catch::Contains(b.set.header.layout_string()));
  }
  CHECK_NOTHROW(b.index->check_layout(b.set.header, "db"));
}

namespace {

// One spec per registered method (search::methods()), so that a method added to the registry is
// tested here without a list to extend: the defaults, or smaller trees and keys for data of a few
// hundred descriptors.
std::vector<std::string> small_data_specs() {
  const std::map<std::string, std::string> small = {
      {"hbst", "hbst:leaf=8"}, {"lsh", "lsh:key=12"}, {"bow", "bow:k=4,levels=3"}};
  std::vector<std::string> specs;
  for (const search::Method& m : search::methods()) specs.push_back(small.count(m.name) ? small.at(m.name) : m.name);
  return specs;
}

}  // namespace

// The registry is the one list of methods and their scores: every method offers at least one score,
// an index offers its method's, the first is the default, and --score's help names them all.
TEST_CASE("search: every registered method lists its scores, and an index offers them", "[search]") {
  REQUIRE(search::methods().size() >= 5);
  Header h;
  h.descriptor = "orb";
  h.descriptor_bits = h.base_bits = 256;
  for (const search::Method& m : search::methods()) {
    INFO(m.name);
    REQUIRE(!m.scores.empty());
    const auto index = search::create_index(m.name, h);
    CHECK(index->scores() == m.scores);
    CHECK(index->resolve_score("") == m.scores.front());
    for (const std::string& s : m.scores) CHECK(index->resolve_score(s) == s);
    CHECK_THROWS_WITH(index->resolve_score("no-such-score"), Catch::Contains("method " + m.name + " offers"));
    CHECK_THAT(search::scores_help(), Catch::Contains(m.name + ": " + m.scores.front()));
  }
}

TEST_CASE("search: every method answers queries from several threads as from one", "[search][threads]") {
  // Index::query is const and documented thread-safe on an index that is not being modified: four
  // threads query one loaded index at once, with every score the method offers and with 1 and 2
  // threads inside each query (bf's multi-threaded kernel), and answer exactly as one thread does.
  // Every registered method, with parameters for this small data where its defaults need more.
  test::TempDir dir;
  for (const std::string& spec : small_data_specs()) {
    INFO(spec);
    Built b = build(spec, {256, 0, 0, 0, 0, 12, 60, 21});
    search::save_index(*b.index, b.set.header, 0, dir.file("db.vpri"));
    const auto loaded = search::load_index(dir.file("db.vpri"));
    const std::size_t n = b.set.images.size();
    for (const std::string& score : loaded.index->scores())
      for (unsigned inner : {1U, 2U}) {
        INFO("score " << score << ", " << inner << " threads inside a query");
        std::vector<std::vector<Hit>> want;
        for (const auto& q : b.set.images) want.push_back(ranked(*loaded.index, q, 60, score, 1));
        std::vector<std::vector<std::vector<Hit>>> got(4, std::vector<std::vector<Hit>>(n));
        std::vector<std::thread> pool;
        for (std::size_t t = 0; t < got.size(); ++t)
          pool.emplace_back([&, t] {
            for (int round = 0; round < 3; ++round)
              for (std::size_t k = 0; k < n; ++k) {
                // Each thread walks the queries in its own order (a rotation, reversed for odd threads).
                const std::size_t i = (t % 2 == 0 ? k + 5 * t : n - 1 - k + 5 * t) % n;
                auto hits = ranked(*loaded.index, b.set.images[i], 60, score, inner);
                if (round == 2) got[t][i] = std::move(hits);
              }
          });
        for (auto& th : pool) th.join();
        for (const auto& g : got) CHECK(g == want);
      }
  }
}

// formats/index.md: every declared length and count of the "huge" examples fails in bounded memory,
// and so does a header length just under the 64 MiB limit in a file of a few bytes.
TEST_CASE("search: index files declaring huge sizes fail cleanly in bounded memory", "[search][limits]") {
  const std::string examples = std::string(VPR_SOURCE_DIR) + "/formats/examples/index/";
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(examples + "invalid"))
    if (e.path().filename().string().find("huge") != std::string::npos) files.push_back(e.path().string());
  REQUIRE(files.size() >= 4);
  test::TempDir dir;
  std::string tiny = test::read_file(examples + "valid/bf-tiny.vpri").substr(0, 40);
  const std::uint32_t length = (64U << 20) - 1;
  std::memcpy(tiny.data() + 12, &length, 4);
  files.push_back(dir.file("header-64mib.vpri"));
  test::write_file(files.back(), tiny);
  for (const std::string& f : files) {
    INFO(f);
    const auto probe = test::probe_memory([&] { search::load_index(f); });
    CHECK(probe.outcome == test::MemoryProbe::Outcome::vpr_error);
    if (test::kMemoryMeasurable) CHECK(probe.peak_growth < (8U << 20));
  }
}

TEST_CASE("search: shard blocks cut the database into contiguous blocks in order (formats/index.md 2.1)", "[search]") {
  for (std::uint64_t n : {0ULL, 1ULL, 7ULL, 111ULL, 1000003ULL, 1ULL << 40})
    for (std::uint64_t count : {1ULL, 2ULL, 3ULL, 8ULL, 13ULL, 1ULL << 20}) {
      INFO(n << " images in " << count << " shards");
      std::uint64_t end = 0, smallest = ~0ULL, largest = 0;
      for (std::uint64_t i = 0; i < count; i += std::max<std::uint64_t>(1, count / 64)) {
        const auto [first, last] = search::shard_block(i, count, n);
        if (count <= 64) CHECK(first == end);  // every shard listed: no gap, no overlap
        CHECK(first == static_cast<std::uint64_t>(static_cast<long double>(i) * n / count));
        smallest = std::min(smallest, last - first);
        largest = std::max(largest, last - first);
        end = last;
      }
      if (count <= 64) CHECK(end == n);
      CHECK(largest - smallest <= 1);
    }
  CHECK_THROWS_AS(search::shard_block(2, 2, 10), UsageError);
  CHECK_THROWS_AS(search::shard_block(0, 0, 10), UsageError);
  CHECK_THROWS_AS(search::shard_block(0, search::kMaxShards + 1, 10), UsageError);
}

TEST_CASE("search: an index file records its shard; unsharded files are shard 0 of 1", "[search]") {
  test::TempDir dir;
  Built b = build("bf", {256, 0, 0, 0, 0, 6, 20, 5});
  search::save_index(*b.index, b.set.header, 0, dir.file("whole.vpri"));
  const auto whole = search::load_index(dir.file("whole.vpri"));
  CHECK(whole.version.str() == "1.4");
  CHECK(whole.shard == search::whole_database(b.index->images()));
  CHECK(whole.shard.count == 1);
  CHECK(whole.shard.images == 6);
  // The digest: CRC-32 of every name with its LF.
  std::string names;
  for (const auto& image : b.index->images()) names += image.name + "\n";
  char hex[9];
  std::snprintf(hex, sizeof hex, "%08x", static_cast<unsigned>(io::crc32_update(0, names.data(), names.size())));
  CHECK(whole.shard.digest == hex);
  // The 6 images as shard 1 of 3 of a database of 18: positions 6..11.
  const search::ShardInfo shard{1, 3, 6, 18, "0badcafe", "12345678"};
  search::save_index(*b.index, b.set.header, 0, dir.file("shard.vpri"), shard);
  CHECK(search::load_index(dir.file("shard.vpri")).shard == shard);
  CHECK(search::index_summary(search::load_index(dir.file("shard.vpri")), "s")["shard"] == shard.to_json());
  // A shard that does not fit the rule is refused on writing.
  CHECK_THROWS_AS(search::save_index(*b.index, b.set.header, 0, dir.file("bad.vpri"),
                                     search::ShardInfo{1, 3, 5, 18, "0badcafe", {}}),
                  UsageError);
  CHECK_THROWS_AS(search::save_index(*b.index, b.set.header, 0, dir.file("bad.vpri"),
                                     search::ShardInfo{0, 2, 0, 18, "0badcafe", {}}),
                  UsageError);
  CHECK(!std::filesystem::exists(dir.file("bad.vpri")));
}

TEST_CASE("search: the content digest covers every field of a record but its id (formats/index.md 2.1)", "[search]") {
  const auto digest = [](const ImageRecord& r) {
    search::ContentDigest d;
    d.add(r);
    return d.hex();
  };
  Built b = build("bf", {256, 0, 0, 0, 0, 2, 20, 5});
  ImageRecord r = b.set.images.front();
  const std::string base = digest(r);
  CHECK(base.size() == 8);
  r.id += 7;
  CHECK(digest(r) == base);
  ImageRecord bit = r;
  bit.descriptors.row(3)[0] ^= 1;
  CHECK(digest(bit) != base);
  ImageRecord kp = r;
  kp.keypoints[2].x += 0.5F;
  CHECK(digest(kp) != base);
  ImageRecord name = r;
  name.name += "x";
  CHECK(digest(name) != base);
  // Order matters: two records in the other order give another digest.
  search::ContentDigest ab, ba;
  ab.add(b.set.images[0]);
  ab.add(b.set.images[1]);
  ba.add(b.set.images[1]);
  ba.add(b.set.images[0]);
  CHECK(ab.hex() != ba.hex());
}

TEST_CASE("search: ShardInfo::from_json reads back to_json and names what breaks the shard rules", "[search]") {
  const search::ShardInfo s{1, 3, 6, 18, "0badcafe", "12345678"};
  CHECK(search::ShardInfo::from_json(s.to_json(), "x") == s);
  search::ShardInfo old = s;
  old.content.clear();
  CHECK(!old.to_json().contains("content"));
  CHECK(search::ShardInfo::from_json(old.to_json(), "x") == old);  // written before 1.4
  CHECK(search::ShardInfo::from_json(s.to_json(), "x").block_images() == 6);
  const auto refused = [&](const char* key, const nlohmann::json& value, const std::string& message) {
    nlohmann::json j = s.to_json();
    if (value.is_null())
      j.erase(key);
    else
      j[key] = value;
    INFO(j.dump());
    CHECK_THROWS_WITH(search::ShardInfo::from_json(j, "f.tsv"), Catch::Matchers::Contains(message));
  };
  refused("index", nullptr, "f.tsv: shard.index is not an unsigned integer");
  refused("count", -3, "f.tsv: shard.count is not an unsigned integer");
  refused("count", 0U, "f.tsv: shard count 0 is not in 1..1048576");
  refused("index", 3U, "f.tsv: shard 3 of 3 (shards are numbered from 0)");
  refused("first", 0U, "f.tsv: shard 1 of 3 over 18 images holds positions 6 to 12 (exclusive), not from 0");
  refused("digest", "0BADCAFE", "f.tsv: shard.digest '0BADCAFE' is not 8 lowercase hex digits");
  refused("content", 5, "f.tsv: shard.content is not a string");
  refused("content", "1234567", "f.tsv: shard.content '1234567' is not 8 lowercase hex digits");
  CHECK_THROWS_WITH(search::ShardInfo::from_json(nlohmann::json::array(), "f.tsv"),
                    Catch::Matchers::Contains("f.tsv: shard is not an object"));
  CHECK_THROWS_AS(search::ShardInfo::from_json(s.to_json(), "f.tsv", 5), FormatError);  // the block holds 6
}

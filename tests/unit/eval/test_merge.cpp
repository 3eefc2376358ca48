// eval::merge_rankings: the shard rules and the merge (formats/ranking.md sec. 4, index.md sec. 2.1).
#include <catch2/catch.hpp>

#include <memory>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/core/shard.hpp>
#include <vpr/eval/merge.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>

using namespace vpr;
using Catch::Matchers::Contains;

namespace {

// The metadata of shard `i` of 2 over 4 images (blocks a, b | c, d), as vpr-query writes it.
nlohmann::json shard_meta(std::uint64_t i) {
  const ShardInfo s{i, 2, 2 * i, 4, "0badcafe", "12345678"};
  return {{"method", "bf"},
          {"threshold", 40},
          {"score", "mutual"},
          {"top", 0},
          {"queries_digest", "01020304"},
          {"index", "db-" + std::to_string(i) + "-of-2.vpri"},
          {"build_seconds", 1.5 + static_cast<double>(i)},
          {"shard", s.to_json()}};
}

std::unique_ptr<eval::RankingReader> reader(const nlohmann::json& meta, const std::string& lines,
                                            const std::string& name) {
  return std::make_unique<eval::RankingReader>(
      std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, eval::ranking_preamble(meta) + lines, name));
}

const std::string kLines0 = "q1\t0\ta\t5\t5\t0.25\nq1\t1\tb\t3\t3\t0.25\nq2\t0\t-\t\t\t0.5\n";
const std::string kLines1 = "q1\t0\tc\t5\t5\t0.5\nq1\t1\td\t4\t4\t0.5\nq2\t0\td\t1\t1\t0.25\n";

std::vector<eval::QueryResult> merge(std::vector<std::unique_ptr<eval::RankingReader>> inputs, std::size_t top,
                                     nlohmann::json* meta = nullptr) {
  std::vector<eval::QueryResult> out;
  const nlohmann::json m = eval::merge_rankings(inputs, top, [&](const eval::QueryResult& q) { out.push_back(q); });
  if (meta) *meta = m;
  return out;
}

std::vector<std::unique_ptr<eval::RankingReader>> two(const nlohmann::json& m0, const nlohmann::json& m1,
                                                      const std::string& lines1 = kLines1) {
  std::vector<std::unique_ptr<eval::RankingReader>> v;
  v.push_back(reader(m1, lines1, "r1.tsv"));  // any order
  v.push_back(reader(m0, kLines0, "r0.tsv"));
  return v;
}

}  // namespace

TEST_CASE("merge: the union of the shards' references, ties by shard, ranks renumbered, times summed", "[eval]") {
  nlohmann::json meta;
  const auto q = merge(two(shard_meta(0), shard_meta(1)), 0, &meta);
  REQUIRE(q.size() == 2);
  CHECK(q[0].query == "q1");
  REQUIRE(q[0].items.size() == 4);
  // a and c tie at 5: shard 0 first.
  CHECK(q[0].items[0].reference == "a");
  CHECK(q[0].items[1].reference == "c");
  CHECK(q[0].items[2].reference == "d");
  CHECK(q[0].items[3].reference == "b");
  for (std::size_t r = 0; r < 4; ++r) CHECK(q[0].items[r].rank == r);
  CHECK(q[0].seconds == Approx(0.75));
  REQUIRE(q[1].items.size() == 1);  // shard 0's empty result adds nothing
  CHECK(q[1].items[0].reference == "d");
  CHECK(!meta.contains("shard"));
  CHECK(!meta.contains("index"));
  CHECK(meta["build_seconds"] == Approx(4.0));
  CHECK(meta["merged"]["shards"] == 2);
  CHECK(meta["merged"]["content"] == "12345678");
  CHECK(meta["merged"]["inputs"] == nlohmann::json({"r0.tsv", "r1.tsv"}));
  CHECK(meta["merged"]["parallel_seconds"] == Approx(2.5 + 0.75));
  CHECK(meta["top"] == 0);
  // --top after merging; the shards' own top bounds it.
  CHECK(merge(two(shard_meta(0), shard_meta(1)), 2)[0].items.size() == 2);
  nlohmann::json m0 = shard_meta(0), m1 = shard_meta(1);
  m0["top"] = m1["top"] = 3;
  CHECK(merge(two(m0, m1), 0, &meta)[0].items.size() == 3);
  CHECK(meta["top"] == 3);
  CHECK(merge(two(m0, m1), 10)[0].items.size() == 3);
  CHECK(merge(two(m0, m1), 1)[0].items.size() == 1);
}

TEST_CASE("merge: shards that do not belong together are refused, naming both files", "[eval]") {
  const auto refused = [](nlohmann::json m1, const std::string& message, const std::string& lines1 = kLines1) {
    CHECK_THROWS_WITH(merge(two(shard_meta(0), std::move(m1), lines1), 0), Contains(message));
  };
  nlohmann::json m = shard_meta(1);
  m["shard"]["content"] = "87654321";
  refused(m,
          "r0.tsv: shard 0 of 2 of a database of 4 images with digest 0badcafe and content digest 12345678, but "
          "r1.tsv is shard 1 of 2 of a database of 4 images with digest 0badcafe and content digest 87654321");
  m = shard_meta(1);
  m["shard"].erase("content");
  refused(m, "r1.tsv: its shard has no content digest");
  m = shard_meta(1);
  m.erase("queries_digest");
  refused(m, "r1.tsv: no queries_digest");
  m = shard_meta(1);
  m["queries_digest"] = "0a0b0c0d";
  refused(m, "r1.tsv: queries_digest \"0a0b0c0d\" differs from r0.tsv's \"01020304\"");
  m = shard_meta(1);
  m.erase("shard");
  refused(m, "r1.tsv: not the ranking of a shard");
  for (const char* key : {"top", "threshold", "method"}) {
    m = shard_meta(1);
    m[key] = 7;
    refused(m, std::string("r0.tsv: ") + key + " ");
  }
  m = shard_meta(1);
  m["verify"] = {{"model", "homography"}};
  refused(m, "r0.tsv: verify (absent) differs from r1.tsv's {\"model\":\"homography\"}");
  // Shard 0's block labelled shard 1: `first` breaks the rule; with it edited too, the references repeat.
  m = shard_meta(0);
  m["shard"]["index"] = 1;
  refused(m, "r1.tsv: metadata: shard 1 of 2 over 4 images holds positions 2 to 4 (exclusive), not from 0");
  refused(shard_meta(1), "r1.tsv: query 'q1': reference 'a' is also ranked by r0.tsv (shard 0)",
          "q1\t0\ta\t5\t5\t0.5\nq2\t0\t-\t\t\t0.5\n");
  refused(shard_meta(1), "r1.tsv: query 'q1' has 3 references, more than the 2 images of shard 1 of 2",
          "q1\t0\tc\t5\t5\t0.5\nq1\t1\td\t4\t4\t0.5\nq1\t2\te\t4\t4\t0.5\nq2\t0\t-\t\t\t0.5\n");
  refused(shard_meta(0), "r0.tsv: shard 0 given twice (also r1.tsv)");
  std::vector<std::unique_ptr<eval::RankingReader>> one;
  one.push_back(reader(shard_meta(1), kLines1, "r1.tsv"));
  CHECK_THROWS_WITH(merge(std::move(one), 0), Contains("shard 0 of 2 is missing"));
  refused(shard_meta(1), "r0.tsv ends after 2 queries, r1.tsv has more", kLines1 + "q3\t0\t-\t\t\t0.5\n");
  refused(shard_meta(1), "r1.tsv: query 1 is 'q9', r0.tsv's is 'q2'", "q1\t0\tc\t5\t5\t0.5\nq9\t0\t-\t\t\t0.5\n");
}

// vpr-query writes a shard's queries_digest in the `#=` summary after the last query, so that its
// queries can stream from a pipe; a ranking written again whole (Python's to_tsv) has it in the `#!`
// metadata. Either is compared, checked once every query has been read.
TEST_CASE("merge: the queries digest from the summary line or the metadata", "[eval]") {
  nlohmann::json m0 = shard_meta(0), m1 = shard_meta(1);
  m0.erase("queries_digest");
  m1.erase("queries_digest");
  const auto summary = [](const char* digest) { return eval::ranking_summary({{"queries_digest", digest}}); };
  std::vector<std::unique_ptr<eval::RankingReader>> v;
  v.push_back(reader(m1, kLines1 + summary("01020304"), "r1.tsv"));
  v.push_back(reader(shard_meta(0), kLines0, "r0.tsv"));
  nlohmann::json meta;
  CHECK(merge(std::move(v), 0, &meta).size() == 2);
  CHECK(meta["queries_digest"] == "01020304");
  v.clear();
  v.push_back(reader(m1, kLines1 + summary("0a0b0c0d"), "r1.tsv"));
  v.push_back(reader(m0, kLines0 + summary("01020304"), "r0.tsv"));
  CHECK_THROWS_WITH(merge(std::move(v), 0), Contains("r1.tsv: queries_digest \"0a0b0c0d\" differs"));
  // vpr-verify's parameters are compared without the paths of the sets it read.
  m0 = shard_meta(0);
  m1 = shard_meta(1);
  m0["verify"] = {{"model", "fundamental"}, {"queries", "/node1/q.h5"}, {"database", "/node1/db.h5"}};
  m1["verify"] = {{"model", "fundamental"}, {"queries", "/node2/q.h5"}, {"database", "/node2/db.h5"}};
  CHECK(merge(two(m0, m1), 0).size() == 2);
  m1["verify"]["model"] = "homography";
  CHECK_THROWS_WITH(merge(two(m0, m1), 0), Contains("r0.tsv: verify "));
}

// The query protocols of vpr-query (search/protocol.hpp): against a built index, any number of
// queries at a time, and the paper's incremental protocol with --every and --min-gap; and vpr-index's
// builds (search/build.hpp): several input sets, shards, all or nothing.
#include <catch2/catch.hpp>

#include <filesystem>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>
#include <vpr/search/build.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/protocol.hpp>
#include <vpr/search/registry.hpp>

#include "testdata.hpp"

using namespace vpr;

namespace {

// A sequence of n images in which image i repeats the descriptors of image i % 3: each image matches
// its earlier repeats exactly and (almost surely) nothing else.
DescriptorSet repeating_sequence(std::size_t n) {
  const DescriptorSet base = test::random_set({256, 0, 0, 0, 0, 3, 30, 5});
  DescriptorSet seq;
  seq.header = base.header;
  for (std::size_t i = 0; i < n; ++i) {
    ImageRecord r = base.images[i % 3];
    r.id = i;
    r.name = "frame" + std::to_string(i);
    seq.images.push_back(std::move(r));
  }
  return seq;
}

std::vector<search::Answer> collect(const std::function<std::uint64_t(const search::AnswerFn&)>& run) {
  std::vector<search::Answer> answers;
  const auto n = run([&](const search::Answer& a) { answers.push_back(a); });
  CHECK(n == answers.size());
  return answers;
}

}  // namespace

TEST_CASE("protocol: queries against an index answer in input order, alike on any number of threads",
          "[search][protocol]") {
  test::TempDir dir;
  const DescriptorSet seq = repeating_sequence(12);
  io::write_set(dir.file("q.vprs"), io::Encoding::stream, seq);
  auto index = search::create_index("bf", seq.header);
  for (std::size_t i = 0; i < 3; ++i) index->add(seq.images[i]);
  index->train();
  search::RankOptions opt;
  opt.query.threshold = 24;
  opt.top = 2;
  std::vector<std::vector<search::Answer>> runs;
  for (unsigned threads : {1U, 3U}) {
    opt.threads = threads;
    auto reader = io::open_reader(dir.file("q.vprs"));
    runs.push_back(collect([&](const search::AnswerFn& f) { return search::rank_queries(*reader, *index, opt, f); }));
  }
  REQUIRE(runs[0].size() == 12);
  for (std::size_t i = 0; i < 12; ++i) {
    INFO("query " << i);
    CHECK(runs[0][i].position == i);
    CHECK(runs[0][i].query.name == "frame" + std::to_string(i));
    search::QueryOptions direct = opt.query;
    auto want = index->query(seq.images[i], direct);
    search::rank_hits(want, 2);
    CHECK(runs[0][i].hits == want);
    REQUIRE(!want.empty());
    CHECK(want[0].image == i % 3);  // its own repeat first
    CHECK(runs[1][i].hits == want);
    CHECK(runs[1][i].position == i);
  }
}

TEST_CASE("protocol: the incremental protocol queries each image against earlier ones min-gap back",
          "[search][protocol]") {
  test::TempDir dir;
  const DescriptorSet seq = repeating_sequence(12);
  io::write_set(dir.file("seq.vprs"), io::Encoding::stream, seq);
  search::RankOptions opt;
  opt.query.threshold = 24;
  const search::IncrementalOptions inc{2, 3};  // every 2nd image; pairs at least 3 positions apart
  auto reader = io::open_reader(dir.file("seq.vprs"));
  auto index = search::create_index("bf", seq.header);
  const auto answers =
      collect([&](const search::AnswerFn& f) { return search::rank_incremental(*reader, *index, opt, inc, f); });
  REQUIRE(answers.size() == 6);  // positions 0, 2, ..., 10
  CHECK(index->images().size() == 6);

  // The same answers from an index of every processed image at once, limited to those min_gap back.
  auto full = search::create_index("bf", seq.header);
  for (std::size_t p = 0; p < 12; p += 2) full->add(seq.images[p]);
  full->train();
  for (std::size_t k = 0; k < answers.size(); ++k) {
    const std::size_t p = 2 * k;
    INFO("position " << p);
    CHECK(answers[k].position == p);
    search::QueryOptions o = opt.query;
    o.limit = 0;
    while (o.limit < 6 && 2 * o.limit + 3 <= p) ++o.limit;
    auto want = full->query(seq.images[p], o);
    search::rank_hits(want, 0);
    CHECK(answers[k].hits == want);
    for (const auto& h : answers[k].hits) CHECK(2 * h.image + 3 <= p);
  }
  // Position 6 repeats position 0 (6 apart); position 4 repeats nothing processed 3 or more back
  // (position 1 was skipped by --every 2).
  REQUIRE(!answers[3].hits.empty());
  CHECK(answers[3].hits[0].image == 0);
  CHECK(answers[2].hits.empty());
  CHECK(answers[0].hits.empty());

  auto again = io::open_reader(dir.file("seq.vprs"));
  auto fresh = search::create_index("bf", seq.header);
  CHECK_THROWS_AS(search::rank_incremental(*again, *fresh, opt, {0, 0}, [](const search::Answer&) {}), UsageError);
}

TEST_CASE("build: shards of several input sets hold the blocks of the whole database, committed all or none",
          "[search][build]") {
  test::TempDir dir;
  const DescriptorSet seq = repeating_sequence(7);
  DescriptorSet first = seq, second = seq;
  first.images.resize(4);
  second.images.erase(second.images.begin(), second.images.begin() + 4);
  io::write_set(dir.file("a.vprs"), io::Encoding::stream, first);
  io::write_set(dir.file("b.vprs"), io::Encoding::stream, second);
  const std::vector<std::string> inputs{dir.file("a.vprs"), dir.file("b.vprs")};
  const auto [method, params] = search::parse_method_spec("bow:k=2,levels=2", "--method", 5);
  std::vector<std::string> stages;
  search::BuildOptions opt;
  opt.progress = [&](const std::string& name, const std::string& unit) -> ProgressFn {
    stages.push_back(name + "/" + unit);
    return [](std::uint64_t, std::optional<std::uint64_t>) {};
  };
  opt.open = [&](std::uint64_t shard) {
    return std::make_unique<io::ByteSink>(search::shard_file(dir.file("db"), shard, 3));
  };
  const auto built = search::build_shards(inputs, *method, params, 3, {0, 1, 2}, opt);
  REQUIRE(built.size() == 3);
  CHECK(stages.front() == "names/images");
  CHECK(stages[1] == "/images");
  CHECK(stages[2] == "training shard 0/descriptors");
  std::vector<std::string> names;
  for (std::uint64_t s = 0; s < 3; ++s) {
    const auto loaded = search::load_index(dir.file("db-" + std::to_string(s) + "-of-3.vpri"));
    CHECK(loaded.shard.index == s);
    CHECK(loaded.shard.count == 3);
    CHECK(loaded.shard.images == 7);
    CHECK(loaded.index->params()["seed"] == 5);
    CHECK(built[s].images == loaded.index->images().size());
    for (const auto& im : loaded.index->images()) names.push_back(im.name);
  }
  std::vector<std::string> all;
  for (const auto& r : seq.images) all.push_back(r.name);
  CHECK(names == all);  // in input order, across both sets

  // A failure at the last shard leaves no shard file.
  opt.open = [&](std::uint64_t shard) -> std::unique_ptr<io::ByteSink> {
    if (shard == 2) throw IoError("no room for shard 2");
    return std::make_unique<io::ByteSink>(search::shard_file(dir.file("none"), shard, 3));
  };
  CHECK_THROWS_AS(search::build_shards(inputs, *method, params, 3, {0, 1, 2}, opt), IoError);
  CHECK_FALSE(std::filesystem::exists(search::shard_file(dir.file("none"), 0, 3)));
  CHECK_FALSE(std::filesystem::exists(search::shard_file(dir.file("none"), 1, 3)));
  // Names are unique across the inputs; shards read files, not stdin.
  CHECK_THROWS_AS(search::build_shards({inputs[0], inputs[0]}, *method, params, 1, {0}, opt), FormatError);
  CHECK_THROWS_AS(search::build_shards({"-"}, *method, params, 2, {0}, opt), UsageError);
  CHECK(search::parse_shard("2/5") == std::pair<std::uint64_t, std::uint64_t>{2, 5});
  for (const char* bad : {"5/5", "1", "a/2", "0/0", "-1/3"}) CHECK_THROWS_AS(search::parse_shard(bad), UsageError);
}

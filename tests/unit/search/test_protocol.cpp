// The query protocols of vpr-query (search/protocol.hpp): against a built index, any number of
// queries at a time, and the paper's incremental protocol with --every and --min-gap.
#include <catch2/catch.hpp>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>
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

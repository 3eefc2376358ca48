// Multi-probe LSH (lib/vpr/search/lsh): parameters, seeded determinism, exactness of every vote,
// planted copies, probe levels, weighted cues, the limit, per-query bookkeeping, threads, the payload
// of formats/index.md sec. 4.3 (round trip, truncation, corruption, structural rules) and recall
// against brute force on real ORB descriptors.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <thread>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include "real_data.hpp"
#include "search_support.hpp"
#include "testdata.hpp"

using namespace vpr;
using vpr::search::Hit;

using namespace vpr::searchtest;

namespace {

// The exact votes: per image p < limit, the query descriptors with a descriptor of p within t (naive).
std::vector<Hit> naive_votes(const DescriptorSet& db, const ImageRecord& q, std::uint32_t t,
                             std::size_t limit = SIZE_MAX) {
  std::vector<Hit> hits;
  for (std::size_t p = 0; p < std::min(limit, db.images.size()); ++p) {
    std::uint32_t c = 0;
    for (std::size_t i = 0; i < q.size(); ++i)
      for (std::size_t j = 0; j < db.images[p].size(); ++j)
        if (test::naive_search_distance(db.header, q, i, db.images[p], j) <= t) {
          ++c;
          break;
        }
    if (c > 0)
      hits.push_back({static_cast<std::uint32_t>(p), static_cast<double>(c) / static_cast<double>(q.size()), c});
  }
  search::rank_hits(hits, 0);
  return hits;
}

// ---- files ----

std::string saved(const search::Index& index, const test::TempDir& dir, const std::string& name = "index.lsh") {
  const std::string path = dir.file(name);
  search::save_index(index, index.layout(), 0.0, path);
  return test::read_file(path);
}

template <class T>
T take(const std::string& s, std::size_t at) {
  REQUIRE(at + sizeof(T) <= s.size());
  T v;
  std::memcpy(&v, s.data() + at, sizeof v);
  return v;
}

}  // namespace

TEST_CASE("lsh: registry entry, parameters and scores", "[lsh]") {
  const Header h = plain_header();
  auto index = search::create_index("lsh", h);
  CHECK(index->method() == "lsh");
  CHECK(index->spec() == "lsh:key=20,probe=2,seed=0,tables=10");
  CHECK(index->scores() == std::vector<std::string>{"votes"});
  CHECK(search::create_index("lsh:tables=64,key=32,probe=3,seed=7", h)->spec() ==
        "lsh:key=32,probe=3,seed=7,tables=64");
  CHECK(search::create_index("lsh:tables=1,key=1,probe=0", h)->spec() == "lsh:key=1,probe=0,seed=0,tables=1");
  for (const char* bad : {"lsh:tables=0", "lsh:tables=65", "lsh:key=0", "lsh:key=33", "lsh:probe=4", "lsh:probe=-1",
                          "lsh:seed=-1", "lsh:key=2.5", "lsh:buckets=3"}) {
    INFO(bad);
    CHECK_THROWS_AS(search::create_index(bad, h), UsageError);
  }
  // Keys longer than the row's bits are refused.
  CHECK_THROWS_AS(search::create_index("lsh:key=20", plain_header(16)), UsageError);
  CHECK_NOTHROW(search::create_index("lsh:key=16", plain_header(16)));
  CHECK(search::methods_help().find("lsh:tables=10,key=20,probe=2,seed=0") != std::string::npos);

  search::QueryOptions o;
  o.score = "mutual";
  CHECK_THROWS_AS(index->query(record(h, 0, BitMatrix(256, 1)), o), UsageError);
  CHECK(run(*index, record(h, 0, BitMatrix(256, 3)), 256).empty());
  const auto s = index->stats();
  CHECK(s["tables"] == 10);
  CHECK(s["key_bits"] == 20);
  CHECK(s["probe"] == 2);
  CHECK(s["probes_per_table"] == 1 + 20 + 190);
  CHECK(s["bucket_size"]["max"] == 0);
  CHECK(search::create_index("lsh:key=32,probe=3", h)->stats()["probes_per_table"] == 1 + 32 + 496 + 4960);
}

TEST_CASE("lsh: deterministic for a seed, different seeds differ", "[lsh]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 10;
  shape.max_keypoints = 80;
  shape.seed = 3;
  const DescriptorSet db = test::random_set(shape);
  auto a = build("lsh:tables=2,key=16,probe=0,seed=5", db);
  auto b = build("lsh:tables=2,key=16,probe=0,seed=5", db);
  auto c = build("lsh:tables=2,key=16,probe=0,seed=6", db);
  CHECK(a->stats() == b->stats());
  const FileParts pa = split_file(saved(*a, dir, "a"));
  CHECK(pa.payload == split_file(saved(*b, dir, "b")).payload);
  const FileParts pc = split_file(saved(*c, dir, "c"));
  CHECK(pc.payload.substr(0, 12 + 4 * 32) != pa.payload.substr(0, 12 + 4 * 32));  // other bit positions
  const search::LoadedIndex loaded = search::load_index(dir.file("a"));
  std::mt19937_64 rng(3);
  bool differs = false;
  for (int k = 0; k < 4; ++k) {
    const Planted p = planted(db, 60, 40, rng);
    for (std::uint32_t t : {10U, 40U, 70U}) {
      const auto ha = run(*a, p.query, t);
      REQUIRE(run(*b, p.query, t) == ha);
      REQUIRE(run(*loaded.index, p.query, t) == ha);
      differs = differs || run(*c, p.query, t) != ha;
    }
  }
  CHECK(differs);
  // The positions depend on the seed only through raw std::mt19937_64 output (formats/index.md
  // sec. 4.3): seed 0, 256 plain bits, the first position of table 0 is floor(x * 256 / 2^64) for the
  // engine's first output x.
  auto z = search::create_index("lsh:tables=1,key=2,probe=0", plain_header());
  const std::string pz = split_file(saved(*z, dir, "z")).payload;
  std::mt19937_64 e(0);
  const std::uint64_t x0 = e(), x1 = e();
  // floor(x * n / 2^64) in long double is exact enough here (n < 2^9, 64-bit mantissa).
  const auto high = [](std::uint64_t x, std::uint64_t n) {
    return static_cast<std::uint32_t>(static_cast<long double>(x) * static_cast<long double>(n) /
                                      18446744073709551616.0L);
  };
  const std::uint32_t p0 = high(x0, 256);
  std::uint32_t p1 = 1 + high(x1, 255);
  if (p1 == p0) p1 = 0;  // the swap of a partial Fisher-Yates shuffle
  CHECK(take<std::uint32_t>(pz, 12) == p0);
  CHECK(take<std::uint32_t>(pz, 16) == p1);
  // Those are the numbers of the C++ standard's mt19937_64 (its 10000th output is fixed by the standard).
  std::mt19937_64 check;
  check.discard(9999);
  CHECK(check() == 9981545732273789042ULL);
}

TEST_CASE("lsh: every vote is real; planted exact copies are always found; exhaustive probing is exact", "[lsh]") {
  for (std::uint64_t seed : {1U, 2U, 3U}) {
    for (std::uint32_t weighted : {0U, 12U}) {
      test::SetShape shape;
      shape.images = 8;
      shape.max_keypoints = 60;
      shape.weighted_bits = weighted;
      shape.seed = seed;
      if (seed == 3) shape.base_bits = 100;  // padding bits
      const DescriptorSet db = test::random_set(shape);
      std::mt19937_64 rng(seed * 7);
      const Planted p = planted(db, 40, 12, rng);
      for (const char* spec : {"lsh", "lsh:tables=3,key=12,probe=0", "lsh:tables=2,key=6,probe=3,seed=9"}) {
        INFO("seed " << seed << " weighted bits " << weighted << " " << spec);
        auto index = build(spec, db);
        for (std::uint32_t t : {0U, 8U, 30U, 60U}) check_votes_are_real(*index, db, p, t);
      }
      // Keys of 3 bits probed at level 3: every bucket is probed, so the votes are exactly the brute force's.
      auto all = build("lsh:tables=1,key=3,probe=3", db);
      for (std::uint32_t t : {0U, 8U, 60U, 120U}) REQUIRE(run(*all, p.query, t) == naive_votes(db, p.query, t));
    }
  }
}

TEST_CASE("lsh: a higher probe level finds a superset on the same tables", "[lsh]") {
  test::SetShape shape;
  shape.images = 12;
  shape.max_keypoints = 100;
  shape.seed = 11;
  const DescriptorSet db = test::random_set(shape);
  std::mt19937_64 rng(11);
  const Planted p = planted(db, 80, 30, rng);
  std::vector<std::unique_ptr<search::Index>> levels;
  for (std::size_t level = 0; level <= 3; ++level)
    levels.push_back(build("lsh:tables=4,key=10,seed=2,probe=" + std::to_string(level), db));
  std::uint64_t total[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < p.query.size(); ++i) {
    const ImageRecord q = single(db.header, p.query, i);
    std::vector<std::vector<Hit>> hits;
    for (const auto& index : levels) hits.push_back(run(*index, q, 40));
    for (std::size_t level = 1; level <= 3; ++level)
      for (const Hit& h : hits[level - 1]) REQUIRE(matches_of(hits[level], h.image) == 1);
    for (std::size_t level = 0; level <= 3; ++level) total[level] += hits[level].size();
  }
  std::cout << "lsh probe levels 0..3, votes of 80 single-descriptor queries: " << total[0] << " " << total[1] << " "
            << total[2] << " " << total[3] << "\n";
  CHECK(total[3] > total[0]);
}

TEST_CASE("lsh: weighted cue distances are d + W x d_cue, at the threshold boundary", "[lsh]") {
  const std::uint32_t w = 3;
  const Header h = weighted_header(16, w);
  for (const char* spec : {"lsh:tables=1,key=3,probe=3", "lsh:tables=8,key=2,probe=2,seed=4"}) {
    INFO(spec);
    auto index = search::create_index(spec, h);
    REQUIRE(index->metric().row_words() == 5);
    const BitMatrix d = rows_with_bits(256, {{1, 50, 99, 200}});
    const BitMatrix c = rows_with_bits(16, {{0, 4}});
    index->add(record(h, 0, d, &c));
    const BitMatrix c_far = rows_with_bits(16, {{0, 4, 5, 6, 7, 8, 9}});
    index->add(record(h, 1, d, &c_far));
    index->train();
    const BitMatrix qd = rows_with_bits(256, {{1, 50, 99, 200, 3, 4, 5, 6, 7}});
    const BitMatrix qc = rows_with_bits(16, {{0, 4, 12, 13}});
    const ImageRecord q = record(h, 9, qd, &qc);
    CHECK(run(*index, q, 11) == std::vector<Hit>{{0, 1.0, 1}});  // 5 + 3 x 2
    CHECK(run(*index, q, 10).empty());
    CHECK(run(*index, q, 5 + 3 * 7) == std::vector<Hit>{{0, 1.0, 1}, {1, 1.0, 1}});
    CHECK(run(*index, q, 5 + 3 * 7 - 1) == std::vector<Hit>{{0, 1.0, 1}});
  }
  // Cue bits are sampled into keys too (never padding): 8 descriptor and 16 cue bits, a key of 24 uses every one.
  Header h2 = weighted_header(16, 2);
  h2.descriptor_bits = h2.base_bits = 8;
  auto all_bits = search::create_index("lsh:tables=1,key=24", h2);
  test::TempDir dir;
  const std::string p = split_file(saved(*all_bits, dir)).payload;
  std::vector<std::uint32_t> pos;
  for (std::size_t k = 0; k < 24; ++k) pos.push_back(take<std::uint32_t>(p, 12 + 4 * k));
  std::sort(pos.begin(), pos.end());
  std::vector<std::uint32_t> expected;
  for (std::uint32_t b = 0; b < 8; ++b) expected.push_back(b);
  for (std::uint32_t b = 0; b < 16; ++b) expected.push_back(64 + b);
  CHECK(pos == expected);
  CHECK_THROWS_AS(search::create_index("lsh:tables=1,key=25", h2), UsageError);
}

TEST_CASE("lsh: one vote per image per query descriptor; the limit; per-query reset; threads", "[lsh]") {
  const Header h = plain_header();
  auto index = search::create_index("lsh:tables=1,key=3,probe=3", h);
  index->add(record(h, 0, rows_with_bits(256, {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}})));
  index->add(record(h, 1, rows_with_bits(256, {{1, 2, 3}})));
  index->add(record(h, 2, rows_with_bits(256, {{100, 101, 102, 103}})));
  index->train();
  const ImageRecord q = record(h, 9, rows_with_bits(256, {{1, 2, 3}, {1, 2}, {200}}));
  auto hits = run(*index, q, 1);
  REQUIRE(hits.size() == 2);
  CHECK(hits[0] == Hit{0, 2.0 / 3.0, 2});
  CHECK(hits[1] == Hit{1, 2.0 / 3.0, 2});
  CHECK(run(*index, q, 1) == hits);
  CHECK(run(*index, q, 1, 1) == std::vector<Hit>{hits[0]});
  CHECK(run(*index, q, 1, 0).empty());
  CHECK(run(*index, q, 0) == std::vector<Hit>{{0, 1.0 / 3.0, 1}, {1, 1.0 / 3.0, 1}});
  CHECK(run(*index, q, 5) == std::vector<Hit>{{0, 1.0, 3}, {1, 1.0, 3}, {2, 1.0 / 3.0, 1}});

  // Per-query bookkeeping: B after A answers as B alone, on a fresh thread and on this one, also when
  // A and B share descriptors (the stamps of A must not hide B's candidates), and across indexes.
  test::SetShape shape;
  shape.images = 20;
  shape.max_keypoints = 200;
  const DescriptorSet db = test::random_set(shape);
  auto deep = build("lsh:tables=6,key=12,probe=2", db);
  std::mt19937_64 rng(5);
  std::vector<ImageRecord> queries;
  for (int k = 0; k < 8; ++k) queries.push_back(planted(db, 100, 20, rng).query);
  queries.push_back(queries[0]);  // a repeat
  std::vector<std::vector<Hit>> alone;
  for (const auto& qr : queries) {
    std::vector<Hit> r;
    std::thread([&] { r = run(*deep, qr, 30); }).join();  // a thread of its own: fresh scratch
    alone.push_back(r);
  }
  for (std::size_t k = 0; k < queries.size(); ++k) {
    run(*index, q, 5);  // another index on this thread in between
    REQUIRE(run(*deep, queries[k], 30) == alone[k]);
  }
  // The limit is that of the votes of the whole index restricted to images < limit.
  for (std::size_t k = 0; k < queries.size(); ++k) {
    std::vector<Hit> expect;
    for (const Hit& hh : alone[k])
      if (hh.image < 10) expect.push_back(hh);
    REQUIRE(run(*deep, queries[k], 30, 10) == expect);
  }

  std::vector<std::vector<std::vector<Hit>>> got(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < got.size(); ++t)
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 5; ++rep)
        for (const auto& qr : queries) got[t].push_back(run(*deep, qr, 30));
    });
  for (auto& th : threads) th.join();
  for (const auto& g : got)
    for (std::size_t k = 0; k < g.size(); ++k) REQUIRE(g[k] == alone[k % queries.size()]);
}

TEST_CASE("lsh: incremental adds answer as a batch build", "[lsh]") {
  test::SetShape shape;
  shape.images = 30;
  shape.max_keypoints = 300;
  shape.seed = 21;
  const DescriptorSet db = test::random_set(shape);
  auto batch = build("lsh:tables=5,key=9,probe=1", db);
  auto inc = search::create_index("lsh:tables=5,key=9,probe=1", db.header);
  std::mt19937_64 rng(21);
  const Planted p = planted(db, 100, 20, rng);
  for (std::size_t i = 0; i < db.images.size(); ++i) {
    REQUIRE(run(*inc, p.query, 40) == run(*batch, p.query, 40, i));  // before adding image i: images < i
    inc->add(db.images[i]);
    inc->train();
  }
  CHECK(inc->stats() == batch->stats());
  test::TempDir dir;
  CHECK(split_file(saved(*inc, dir, "i")).payload == split_file(saved(*batch, dir, "b")).payload);
  // Small buckets (key 9 over ~4500 descriptors) moved and the pool compacted: still every vote real.
  check_votes_are_real(*inc, db, p, 40);
}

TEST_CASE("lsh: save and load round trip", "[lsh]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 9;
  shape.max_keypoints = 100;
  shape.weighted_bits = 10;
  shape.base_bits = 200;
  shape.seed = 41;
  const DescriptorSet db = test::random_set(shape);
  auto index = build("lsh:tables=7,key=11,probe=2,seed=99", db);
  const std::string path = dir.file("a.lsh");
  search::save_index(*index, db.header, 1.5, path);
  const search::LoadedIndex loaded = search::load_index(path);
  REQUIRE(loaded.index->method() == "lsh");
  CHECK(loaded.index->spec() == index->spec());
  CHECK(loaded.index->images() == index->images());
  CHECK(loaded.index->descriptors() == index->descriptors());
  CHECK(loaded.index->stats() == index->stats());
  std::mt19937_64 rng(41);
  for (int k = 0; k < 4; ++k) {
    const Planted p = planted(db, 50, 10, rng);
    for (std::uint32_t t : {0U, 10U, 40U}) REQUIRE(run(*loaded.index, p.query, t) == run(*index, p.query, t));
  }
  search::save_index(*loaded.index, db.header, 1.5, dir.file("b.lsh"));
  CHECK(test::read_file(dir.file("b.lsh")) == test::read_file(path));
  // Adding to the loaded index equals adding to the original.
  ImageRecord extra = db.images[2];
  extra.id = 77;
  index->add(extra);
  loaded.index->add(extra);
  CHECK(loaded.index->stats() == index->stats());
  CHECK(split_file(saved(*loaded.index, dir, "c")).payload == split_file(saved(*index, dir, "d")).payload);
  // An empty index round-trips.
  auto empty = search::create_index("lsh", db.header);
  search::save_index(*empty, db.header, 0, dir.file("e.lsh"));
  CHECK(search::load_index(dir.file("e.lsh")).index->descriptors() == 0);
}

TEST_CASE("lsh: truncated, corrupted and structurally wrong payloads fail cleanly", "[lsh]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 4;
  shape.max_keypoints = 16;
  shape.base_bits = 100;  // R = 2, bits 100..127 are padding
  shape.seed = 51;
  const DescriptorSet db = test::random_set(shape);
  auto index = build("lsh:tables=3,key=5,probe=1", db);
  const std::string file = saved(*index, dir);
  const FileParts parts = split_file(file);
  const std::string cut = dir.file("cut.lsh");
  REQUIRE(parts.payload.size() == 12 + 3 * 5 * 4 + 8 + 16 * index->descriptors());

  // Flips of valid row bits, or of a position to another valid one, still load.
  CHECK(check_damage(file, cut, db, 1, "lsh") > 0);

  const auto rejects = [&](const std::string& payload, const std::string& needle) {
    INFO("expecting: " << needle);
    test::write_file(cut, with_payload(parts.before, payload));
    try {
      search::load_index(cut);
      FAIL("loaded");
    } catch (const TruncatedError& e) {
      FAIL("truncated instead: " << e.what());
    } catch (const FormatError& e) {
      const std::string what = e.what();
      CHECK(what.find("lsh payload") != std::string::npos);
      CHECK(what.find(needle) != std::string::npos);
    }
  };
  const auto patch = [&](std::size_t at, const auto& v) {
    std::string s = parts.payload;
    std::memcpy(s.data() + at, &v, sizeof v);
    return s;
  };
  // Offsets: 0 R, 4 T, 8 K, 12 positions (15 x u32), 72 row count, 80 rows (2 words each).
  rejects(patch(0, std::uint32_t{3}), "row words");
  rejects(patch(4, std::uint32_t{4}), "tables");
  rejects(patch(8, std::uint32_t{6}), "tables");
  rejects(patch(12, std::uint32_t{100}), "is not a bit of the row");
  rejects(patch(12, std::uint32_t{128}), "is not a bit of the row");
  rejects(patch(12, take<std::uint32_t>(parts.payload, 16)), "used twice");
  rejects(patch(72, std::uint64_t{index->descriptors() - 1}), "rows, the image table has");
  rejects(patch(80 + 8, std::uint64_t{1} << 40), "padding bits");
  // A huge count fails without allocating it.
  std::string huge = parts.payload.substr(0, 72);
  const std::uint64_t big = std::uint64_t{1} << 40;
  huge.append(reinterpret_cast<const char*>(&big), 8);
  test::write_file(cut, with_payload(parts.before, huge));
  CHECK_THROWS_AS(search::load_index(cut), FormatError);
}

// Recall on real ORB descriptors of the corridor reference traversal: the fraction of the exact
// (query descriptor, image) matches within the paper's threshold (bf "nearest": each query
// descriptor's nearest neighbour in the image within the threshold) that LSH finds when every 5th
// image is queried against all the others.
TEST_CASE("lsh: recall against brute force on real ORB descriptors", "[lsh][real]") {
  const Header h = test::orb_header();
  const std::vector<ImageRecord> images = test::orb_records("corridor/ref.txt");
  REQUIRE(images.size() == 111);
  auto bf = search::create_index("bf", h);
  auto l2 = search::create_index("lsh", h);
  auto l0 = search::create_index("lsh:probe=0", h);
  for (const auto& r : images) {
    bf->add(r);
    l2->add(r);
    l0->add(r);
  }
  const std::uint32_t t = search::threshold_from_ratio(0.1, h.augmented_bits());
  search::QueryOptions o;
  o.threshold = t;
  o.score = "nearest";
  std::uint64_t exact = 0, found2 = 0, found0 = 0;
  for (std::size_t qi = 0; qi < images.size(); qi += 5) {
    const auto e = bf->query(images[qi], o);
    const auto f2 = run(*l2, images[qi], t);
    const auto f0 = run(*l0, images[qi], t);
    for (const Hit& hit : e) {
      if (hit.image == qi) continue;
      exact += hit.matches;
      const std::uint32_t m2 = matches_of(f2, hit.image), m0 = matches_of(f0, hit.image);
      REQUIRE(m2 <= hit.matches);
      REQUIRE(m0 <= m2);
      found2 += m2;
      found0 += m0;
    }
    for (const Hit& hit : f2) REQUIRE(matches_of(e, hit.image) >= hit.matches);
  }
  const double r2 = static_cast<double>(found2) / static_cast<double>(exact);
  const double r0 = static_cast<double>(found0) / static_cast<double>(exact);
  std::cout << "lsh on corridor ORB (threshold " << t << "): exact matches " << exact << ", found by lsh (probe 2) "
            << found2 << " (recall " << r2 << "), by lsh:probe=0 " << found0 << " (recall " << r0 << ")\n";
  CHECK(r2 > 0.95);
  CHECK(r0 > 0.6);
}

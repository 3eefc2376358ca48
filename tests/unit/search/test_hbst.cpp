// HBST (lib/vpr/search/hbst): the split rule of the paper's tree, exactness of every reported match,
// the HBST library's own synthetic expectations, incremental insertion, weighted cues, and the payload
// of formats/index.md sec. 4.2 (round trip, truncation, corruption, every structural rule).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstring>
#include <functional>
#include <iostream>
#include <map>
#include <random>
#include <set>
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

// ---- the payload (formats/index.md sec. 4.2), parsed independently of the implementation ----

struct Entry {
  std::uint32_t image = 0, keypoint = 0;
  std::vector<std::uint64_t> row;
};
struct PNode {
  bool leaf = true;
  std::uint32_t bit = 0;
  bool splittable = true;
  std::vector<Entry> entries;
  std::size_t child[2] = {0, 0};
};
struct Tree {
  std::uint32_t row_words = 0;
  std::vector<PNode> nodes;  // nodes[0] is the root
};

template <class T>
T take(const std::string& s, std::size_t& at) {
  REQUIRE(at + sizeof(T) <= s.size());
  T v;
  std::memcpy(&v, s.data() + at, sizeof v);
  at += sizeof v;
  return v;
}

std::size_t parse_node(const std::string& p, std::size_t& at, Tree& t) {
  const auto kind = take<std::uint8_t>(p, at);
  REQUIRE(kind <= 1);
  const std::size_t index = t.nodes.size();
  t.nodes.emplace_back();
  if (kind == 0) {
    t.nodes[index].splittable = take<std::uint8_t>(p, at) != 0;
    const auto n = take<std::uint32_t>(p, at);
    for (std::uint32_t i = 0; i < n; ++i) {
      Entry e;
      e.image = take<std::uint32_t>(p, at);
      e.keypoint = take<std::uint32_t>(p, at);
      for (std::uint32_t w = 0; w < t.row_words; ++w) e.row.push_back(take<std::uint64_t>(p, at));
      t.nodes[index].entries.push_back(std::move(e));
    }
  } else {
    t.nodes[index].leaf = false;
    t.nodes[index].bit = take<std::uint32_t>(p, at);
    const std::size_t c0 = parse_node(p, at, t);
    const std::size_t c1 = parse_node(p, at, t);
    t.nodes[index].child[0] = c0;
    t.nodes[index].child[1] = c1;
  }
  return index;
}

Tree parse_payload(const std::string& p) {
  Tree t;
  std::size_t at = 0;
  t.row_words = take<std::uint32_t>(p, at);
  const auto m = take<std::uint64_t>(p, at);
  parse_node(p, at, t);
  REQUIRE(at == p.size());
  REQUIRE(t.nodes.size() == m);
  return t;
}

bool bit_of(const std::vector<std::uint64_t>& row, std::uint32_t b) { return ((row[b / 64] >> (b % 64)) & 1U) != 0; }

// Saves `index` and returns the file's bytes.
std::string saved(const search::Index& index, const test::TempDir& dir, const std::string& name = "index.hbst") {
  const std::string path = dir.file(name);
  search::save_index(index, index.layout(), 0.0, path);
  return test::read_file(path);
}

Tree tree_of(const search::Index& index, const test::TempDir& dir) {
  return parse_payload(split_file(saved(index, dir)).payload);
}

// The split rule at every node, for a tree built by one train() over all its descriptors (each split
// was then decided on exactly the descriptors now below it): a split node's bit is unused on its path
// and is the unused bit with the least |n - 2 ones| (ties to the lowest bit) with |0.5 - f| < delta; a
// leaf with at least `leaf` descriptors has no such bit. Every entry follows its path and no bit is
// reused on a path. With splits = false the split nodes are not checked (trees built incrementally,
// whose splits were decided on fewer descriptors); with leaves = false neither are the leaves.
// Returns the maximum depth.
std::size_t check_tree(const Tree& t, std::size_t leaf, double delta, bool splits = true, bool leaves = true) {
  const std::uint32_t bits = t.row_words * 64;
  std::size_t max_depth = 0;
  // (node, used bits on the path, path constraints)
  std::vector<std::tuple<std::size_t, std::vector<bool>, std::vector<std::pair<std::uint32_t, bool>>>> stack;
  stack.emplace_back(0, std::vector<bool>(bits, false), std::vector<std::pair<std::uint32_t, bool>>{});
  const std::function<void(std::size_t, std::vector<const Entry*>&)> collect = [&](std::size_t n,
                                                                                   std::vector<const Entry*>& out) {
    const PNode& node = t.nodes[n];
    if (node.leaf) {
      for (const Entry& e : node.entries) out.push_back(&e);
    } else {
      collect(node.child[0], out);
      collect(node.child[1], out);
    }
  };
  // The best unused bit of a group, or bits if none qualifies.
  const auto best_bit = [&](const std::vector<const Entry*>& group, const std::vector<bool>& used) {
    const std::size_t n = group.size();
    std::uint32_t best = bits;
    std::size_t best_dev = SIZE_MAX;
    for (std::uint32_t b = 0; b < bits; ++b) {
      if (used[b]) continue;
      std::size_t ones = 0;
      for (const Entry* e : group) ones += bit_of(e->row, b) ? 1U : 0U;
      const std::size_t dev = 2 * ones > n ? 2 * ones - n : n - 2 * ones;
      if (dev < best_dev) best_dev = dev, best = b;
    }
    if (best == bits) return bits;
    std::size_t ones = 0;
    for (const Entry* e : group) ones += bit_of(e->row, best) ? 1U : 0U;
    return std::abs(0.5 - static_cast<double>(ones) / static_cast<double>(n)) < delta ? best : bits;
  };
  while (!stack.empty()) {
    auto [n, used, path] = stack.back();
    stack.pop_back();
    const PNode& node = t.nodes[n];
    max_depth = std::max(max_depth, path.size());
    std::vector<const Entry*> group;
    collect(n, group);
    if (node.leaf) {
      for (const Entry& e : node.entries)
        for (const auto& [b, side] : path) REQUIRE(bit_of(e.row, b) == side);
      if (leaves && node.entries.size() >= leaf) {
        REQUIRE(best_bit(group, used) == bits);
        REQUIRE_FALSE(node.splittable);
      }
      continue;
    }
    REQUIRE(node.bit < bits);
    REQUIRE_FALSE(used[node.bit]);  // no bit reused on a path
    if (splits) {
      REQUIRE(group.size() >= leaf);
      REQUIRE(best_bit(group, used) == node.bit);
    }
    used[node.bit] = true;
    for (int side = 0; side < 2; ++side) {
      auto p = path;
      p.emplace_back(node.bit, side == 1);
      stack.emplace_back(node.child[side], used, p);
    }
  }
  return max_depth;
}

// Writes a payload of an explicit tree (rows of 2 words).
struct W {
  std::string s;
  template <class T>
  W& put(T v) {
    s.append(reinterpret_cast<const char*>(&v), sizeof v);
    return *this;
  }
  W& entry(std::uint32_t image, std::uint32_t kp, std::uint64_t w0, std::uint64_t w1) {
    return put(image).put(kp).put(w0).put(w1);
  }
};

}  // namespace

TEST_CASE("hbst: registry entry, parameters and scores", "[hbst]") {
  const Header h = plain_header();
  auto index = search::create_index("hbst", h);
  CHECK(index->method() == "hbst");
  CHECK(index->spec() == "hbst:delta=0.1,leaf=50");
  CHECK(index->scores() == std::vector<std::string>{"matches"});
  CHECK(search::create_index("hbst:leaf=7,delta=0.25", h)->spec() == "hbst:delta=0.25,leaf=7");
  CHECK(search::create_index("hbst:delta=0.5", h)->spec() == "hbst:delta=0.5,leaf=50");
  CHECK_THROWS_AS(search::create_index("hbst:delta=0", h), UsageError);
  CHECK_THROWS_AS(search::create_index("hbst:delta=0.6", h), UsageError);
  CHECK_THROWS_AS(search::create_index("hbst:leaf=0", h), UsageError);
  CHECK_THROWS_AS(search::create_index("hbst:leaf=2.5", h), UsageError);
  CHECK_THROWS_AS(search::create_index("hbst:depth=3", h), UsageError);

  search::QueryOptions o;
  o.score = "mutual";
  CHECK_THROWS_AS(index->query(record(h, 0, BitMatrix(256, 1)), o), UsageError);
  // An empty index answers nothing and has one empty leaf.
  CHECK(run(*index, record(h, 0, BitMatrix(256, 3)), 256).empty());
  const auto s = index->stats();
  CHECK(s["leaves"] == 1);
  CHECK(s["nodes"] == 1);
  CHECK(s["depth"] == 0);
  CHECK(s["leaf_size"]["max"] == 0);
}

// The HBST library's own unit tests (srrg_hbst, Schlegel & Grisetti 2018): seed 0, 10 images x 1000 descriptors
// made by setting 18 random bits (so some descriptors have fewer than 18); a training image's own
// descriptors find all 1000 of its descriptors at distance 0 (HBST's tau = 1, distance < tau); the same
// descriptors with 10 more random bits set find 250..400 of them at HBST's tau = 10 (distance <= 9).
// Like the library's test it uses its default leaf size 100 and maximum_partitioning 0.45 ("noisy,
// synthetic case"): with delta 0.1 no bit of such sparse descriptors (f about 0.07) ever qualifies and
// the tree stays one exhaustive leaf. Images are added one by one, each followed by training, as the
// library's add() does.
TEST_CASE("hbst: the HBST library's synthetic expectations", "[hbst]") {
  const Header h = plain_header();
  std::mt19937_64 rng(0);
  std::vector<ImageRecord> images;
  for (std::uint64_t i = 0; i < 10; ++i) {
    BitMatrix m(256, 1000);
    for (std::size_t k = 0; k < 1000; ++k)
      for (int j = 0; j < 18; ++j) m.set(k, rng() % 256, true);
    images.push_back(record(h, i, m));
  }
  auto index = search::create_index("hbst:leaf=100,delta=0.45", h);
  for (const ImageRecord& r : images) {
    index->add(r);
    index->train();
  }
  REQUIRE(index->descriptors() == 10000);
  REQUIRE(index->stats()["leaves"] > 1);

  for (std::uint32_t i = 0; i < 10; ++i) {
    const auto hits = run(*index, images[i], 0);
    REQUIRE(matches_of(hits, i) == 1000);
    REQUIRE(hits.front().image == i);
    REQUIRE(hits.front().score == 1.0);
  }

  BitMatrix noisy = images[0].descriptors;
  for (std::size_t k = 0; k < 1000; ++k)
    for (int j = 0; j < 10; ++j) noisy.set(k, rng() % 256, true);
  const std::uint32_t found = matches_of(run(*index, record(h, 99, noisy), 9), 0);
  std::cout << "hbst synthetic: noisy copy of image 0 (10 bits set, distance <= 9) finds " << found << " of 1000\n";
  CHECK(found > 250);
  CHECK(found < 400);
}

TEST_CASE("hbst: every reported match is real; planted exact copies are always found", "[hbst]") {
  for (std::uint64_t seed : {1U, 2U, 3U, 4U}) {
    for (std::uint32_t weighted : {0U, 12U}) {
      test::SetShape shape;
      shape.images = 8;
      shape.max_keypoints = 60;
      shape.weighted_bits = weighted;
      shape.seed = seed;
      if (seed == 4) shape.base_bits = 100;  // a width that is not a multiple of 64 (padding bits)
      const DescriptorSet db = test::random_set(shape);
      for (const char* spec : {"hbst:leaf=4,delta=0.1", "hbst:leaf=2,delta=0.5", "hbst:leaf=1000"}) {
        INFO("seed " << seed << " weighted bits " << weighted << " " << spec);
        auto index = build(spec, db);
        if (std::string(spec) != "hbst:leaf=1000") REQUIRE(index->stats()["depth"] > 3);
        std::mt19937_64 rng(seed * 7);
        const Planted p = planted(db, 40, 12, rng);
        for (std::uint32_t t : {0U, 8U, 30U, 60U}) check_votes_are_real(*index, db, p, t);
      }
    }
  }
}

TEST_CASE("hbst: a query descriptor votes once per image; the limit; repeated and concurrent queries", "[hbst]") {
  const Header h = plain_header();
  auto index = search::create_index("hbst:leaf=1000", h);
  // Image 0 holds three copies of one string, image 1 one copy, image 2 a different string.
  const BitMatrix a = rows_with_bits(256, {{1, 2, 3}, {1, 2, 3}, {1, 2, 3}});
  index->add(record(h, 0, a));
  index->add(record(h, 1, rows_with_bits(256, {{1, 2, 3}})));
  index->add(record(h, 2, rows_with_bits(256, {{100, 101, 102, 103}})));
  index->train();
  const ImageRecord q = record(h, 9, rows_with_bits(256, {{1, 2, 3}, {1, 2}, {200}}));
  auto hits = run(*index, q, 1);
  REQUIRE(hits.size() == 2);
  CHECK(hits[0] == Hit{0, 2.0 / 3.0, 2});
  CHECK(hits[1] == Hit{1, 2.0 / 3.0, 2});
  CHECK(run(*index, q, 1) == hits);  // counters are reset between queries
  CHECK(run(*index, q, 1, 1) == std::vector<Hit>{hits[0]});
  CHECK(run(*index, q, 1, 0).empty());
  CHECK(run(*index, q, 0) == std::vector<Hit>{{0, 1.0 / 3.0, 1}, {1, 1.0 / 3.0, 1}});
  // {200} is at distance 4 from {1,2,3} and 5 from {100..103}; {1,2,3} and {1,2} are 7 and 6 from it.
  CHECK(run(*index, q, 5) == std::vector<Hit>{{0, 1.0, 3}, {1, 1.0, 3}, {2, 1.0 / 3.0, 1}});

  // Concurrent queries on a deep tree give the answers of sequential ones.
  test::SetShape shape;
  shape.images = 20;
  shape.max_keypoints = 200;
  const DescriptorSet db = test::random_set(shape);
  auto deep = build("hbst:leaf=8", db);
  std::mt19937_64 rng(5);
  std::vector<ImageRecord> queries;
  for (int k = 0; k < 8; ++k) queries.push_back(planted(db, 100, 20, rng).query);
  std::vector<std::vector<Hit>> expected;
  for (const auto& qr : queries) expected.push_back(run(*deep, qr, 20));
  std::vector<std::vector<std::vector<Hit>>> got(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < got.size(); ++t)
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 5; ++rep)
        for (const auto& qr : queries) got[t].push_back(run(*deep, qr, 20));
    });
  for (auto& th : threads) th.join();
  for (const auto& g : got)
    for (std::size_t k = 0; k < g.size(); ++k) REQUIRE(g[k] == expected[k % queries.size()]);
}

TEST_CASE("hbst: split rule on hand-made leaves", "[hbst]") {
  const Header h = plain_header(64);
  test::TempDir dir;

  SECTION("the most balanced unused bit wins, not the lowest qualifying one") {
    // bit 2: f = 1/4 (|0.5 - f| = 0.25 < 0.3 qualifies), bit 9: f = 1/2 (perfect), bit 0: f = 1.
    auto index = search::create_index("hbst:leaf=4,delta=0.3", h);
    for (std::uint64_t i = 0; i < 4; ++i) {
      const std::vector<std::vector<std::vector<std::uint32_t>>> d{{{0, 2, 9}}, {{0, 9}}, {{0}}, {{0}}};
      index->add(record(h, i, rows_with_bits(64, d[i])));
    }
    CHECK(index->stats()["leaves"] == 1);  // nothing happens before train()
    CHECK(index->stats()["pending_leaves"] == 1);
    index->train();
    const Tree t = tree_of(*index, dir);
    REQUIRE(t.nodes.size() == 3);
    CHECK_FALSE(t.nodes[0].leaf);
    CHECK(t.nodes[0].bit == 9);
    CHECK(t.nodes[1].entries.size() == 2);  // the 0-side: images 2, 3
    CHECK(t.nodes[1].entries[0].image == 2);
    CHECK(t.nodes[2].entries[0].image == 0);
    CHECK(index->stats()["depth"] == 1);
    // A query descriptor without bit 9 only sees the 0-side, whatever the threshold.
    const auto hits = run(*index, record(h, 9, rows_with_bits(64, {{0, 2}})), 64);
    CHECK(hits == std::vector<Hit>{{2, 1.0, 1}, {3, 1.0, 1}});
  }

  SECTION("ties go to the lowest bit; children are re-checked recursively") {
    // Bits 5 and 7 both have f = 1/2 over the 8 descriptors; with leaf 2, every child splits on.
    std::vector<std::vector<std::uint32_t>> d;
    for (std::uint32_t k = 0; k < 8; ++k) {
      std::vector<std::uint32_t> bits{0};
      if (k & 1U) bits.push_back(5);
      if (k & 2U) bits.push_back(7);
      if (k & 4U) bits.push_back(11);
      d.push_back(bits);
    }
    auto index = search::create_index("hbst:leaf=2,delta=0.1", h);
    index->add(record(h, 0, rows_with_bits(64, d)));
    index->train();
    const Tree t = tree_of(*index, dir);
    CHECK(t.nodes[0].bit == 5);
    CHECK(check_tree(t, 2, 0.1) == 3);  // 5, then 7, then 11: eight leaves of one
    CHECK(index->stats()["leaves"] == 8);
    CHECK(index->stats()["leaf_size"]["max"] == 1);
  }

  SECTION("no balanced bit: one unsplittable leaf until new descriptors make a bit balanced") {
    // 8 descriptors; bit 10 is set in one of them (f = 1/8, |0.5 - f| = 0.375 >= 0.3).
    std::vector<std::vector<std::uint32_t>> d(8, std::vector<std::uint32_t>{1, 2, 3});
    d[0].push_back(10);
    auto index = search::create_index("hbst:leaf=4,delta=0.3", h);
    index->add(record(h, 0, rows_with_bits(64, d)));
    index->train();
    auto s = index->stats();
    CHECK(s["leaves"] == 1);
    CHECK(s["unsplittable_leaves"] == 1);
    CHECK(s["leaf_size"]["max"] == 8);
    Tree t = tree_of(*index, dir);
    REQUIRE(t.nodes.size() == 1);
    CHECK_FALSE(t.nodes[0].splittable);
    index->train();  // nothing new: nothing changes
    CHECK(index->stats()["unsplittable_leaves"] == 1);

    // 3 more with bit 10: f = 4/11, |0.5 - f| = 0.136 < 0.3.
    index->add(record(h, 1, rows_with_bits(64, {{1, 2, 3, 10}, {1, 2, 3, 10}, {1, 2, 3, 10}})));
    CHECK(index->stats()["unsplittable_leaves"] == 0);  // it received descriptors: re-check pending
    index->train();
    s = index->stats();
    CHECK(s["leaves"] == 2);
    CHECK(s["unsplittable_leaves"] == 2);  // both children hold >= 4 identical-ish strings
    t = tree_of(*index, dir);
    CHECK(t.nodes[0].bit == 10);
    CHECK(t.nodes[1].entries.size() == 7);
    CHECK(t.nodes[2].entries.size() == 4);
  }
}

TEST_CASE("hbst: the split rule holds at every node of batch-built trees; no bit is reused on a path", "[hbst]") {
  test::TempDir dir;
  for (std::uint64_t seed : {11U, 12U}) {
    test::SetShape shape;
    shape.images = 10;
    shape.max_keypoints = 80;
    shape.weighted_bits = seed == 12 ? 20 : 0;
    shape.base_bits = seed == 12 ? 70 : 256;
    shape.seed = seed;
    DescriptorSet db = test::random_set(shape);
    // Make the data lopsided so that unsplittable leaves appear: an image copies one string many times.
    std::size_t copies = 1;
    while (db.images[copies].size() < 5) ++copies;
    for (std::size_t k = 0; k < db.images[copies].size(); ++k) {
      std::copy_n(db.images[0].descriptors.row(0), db.images[0].descriptors.stride_words(),
                  db.images[copies].descriptors.row(k));
      if (db.header.cue_bits > 0)
        std::copy_n(db.images[0].cue_bits.row(0), db.images[0].cue_bits.stride_words(),
                    db.images[copies].cue_bits.row(k));
    }
    for (const auto& [leaf, delta] : std::vector<std::pair<std::size_t, double>>{{3, 0.1}, {10, 0.05}, {5, 0.5}}) {
      const std::string spec = "hbst:leaf=" + std::to_string(leaf) + ",delta=" + std::to_string(delta);
      INFO(spec << " seed " << seed);
      auto index = build(spec, db);
      const Tree t = tree_of(*index, dir);
      CHECK(t.row_words == index->metric().row_words());
      const std::size_t depth = check_tree(t, leaf, delta);
      const auto s = index->stats();
      CHECK(s["depth"] == depth);
      CHECK(s["nodes"] == t.nodes.size());
      if (leaf == 3) CHECK(s["unsplittable_leaves"] >= 1);
      std::size_t stored = 0;
      for (const PNode& n : t.nodes) stored += n.entries.size();
      CHECK(stored == index->descriptors());
    }
  }
}

TEST_CASE("hbst: large unsplittable leaves re-checked incrementally split as if counted afresh", "[hbst]") {
  // Three prototypes with noise; images of 40 descriptors arrive one by one, mostly copies of
  // prototype 0 at first, so a large leaf stays unsplittable (caching its bit counts) until enough
  // other strings arrive. The same insertions with a save and load after every train() (which drops
  // every cache) must give the same tree; every leaf of at least `leaf` must be truly unsplittable.
  test::TempDir dir;
  const Header h = plain_header();
  std::mt19937_64 rng(61);
  std::vector<std::vector<std::uint32_t>> proto(3);
  for (auto& p : proto)
    for (int k = 0; k < 30; ++k) p.push_back(static_cast<std::uint32_t>(rng() % 256));
  auto cached = search::create_index("hbst:leaf=20,delta=0.3", h);
  std::unique_ptr<search::Index> reloaded = search::create_index("hbst:leaf=20,delta=0.3", h);
  for (std::uint64_t i = 0; i < 14; ++i) {
    std::vector<std::vector<std::uint32_t>> rows;
    for (int k = 0; k < 40; ++k) {
      const std::size_t which = i < 4 ? 0 : rng() % 3;
      auto bits = proto[which];
      if (rng() % 4 == 0) bits.push_back(static_cast<std::uint32_t>(rng() % 256));  // rare noise
      rows.push_back(bits);
    }
    const ImageRecord r = record(h, i, rows_with_bits(256, rows));
    cached->add(r);
    cached->train();
    reloaded->add(r);
    reloaded->train();
    const std::string path = dir.file("r.hbst");
    search::save_index(*reloaded, h, 0.0, path);
    reloaded = search::load_index(path).index;
    if (i == 3) CHECK(cached->stats()["unsplittable_leaves"] >= 1);
  }
  CHECK(split_file(saved(*cached, dir, "x.hbst")).payload == split_file(saved(*reloaded, dir, "y.hbst")).payload);
  check_tree(tree_of(*cached, dir), 20, 0.3, false, true);
  CHECK(cached->stats() == reloaded->stats());
}

TEST_CASE("hbst: incremental insertion with train() after each image", "[hbst]") {
  for (std::uint64_t seed : {21U, 22U}) {
    test::SetShape shape;
    shape.images = 12;
    shape.max_keypoints = 120;
    shape.seed = seed;
    const DescriptorSet db = test::random_set(shape);
    auto batch = build("hbst:leaf=6", db);
    auto incremental = search::create_index("hbst:leaf=6", db.header);
    for (const ImageRecord& r : db.images) {
      incremental->add(r);
      incremental->train();
    }
    CHECK(incremental->descriptors() == batch->descriptors());
    CHECK(incremental->images() == batch->images());
    std::mt19937_64 rng(seed);
    const Planted p = planted(db, 60, 10, rng);
    for (const auto* index : {batch.get(), incremental.get()}) {
      for (std::uint32_t i = 0; i < db.images.size(); ++i)  // every image finds all of itself
        if (db.images[i].size() > 0) REQUIRE(matches_of(run(*index, db.images[i], 0), i) == db.images[i].size());
      check_votes_are_real(*index, db, p, 0);
      check_votes_are_real(*index, db, p, 12);
    }
    // Querying without train() is still exact in its (unsplit) leaves.
    auto untrained = search::create_index("hbst:leaf=6", db.header);
    for (const ImageRecord& r : db.images) untrained->add(r);
    check_votes_are_real(*untrained, db, p, 12);
  }
}

TEST_CASE("hbst: weighted cue distances are d + W x d_cue, at the threshold boundary", "[hbst]") {
  const std::uint32_t w = 3;
  const Header h = weighted_header(16, w);
  auto index = search::create_index("hbst", h);
  REQUIRE(index->metric().row_words() == 5);
  // Database: one descriptor per image. Query: the same string with 5 descriptor bits and 2 cue
  // bits different: distance 5 + 3 x 2 = 11.
  const BitMatrix d = rows_with_bits(256, {{1, 50, 99, 200}});
  const BitMatrix c = rows_with_bits(16, {{0, 4}});
  index->add(record(h, 0, d, &c));
  const BitMatrix c_far = rows_with_bits(16, {{0, 4, 5, 6, 7, 8, 9}});  // 5 cue bits from c
  index->add(record(h, 1, d, &c_far));
  index->train();
  const BitMatrix qd = rows_with_bits(256, {{1, 50, 99, 200, 3, 4, 5, 6, 7}});
  const BitMatrix qc = rows_with_bits(16, {{0, 4, 12, 13}});
  const ImageRecord q = record(h, 9, qd, &qc);
  CHECK(run(*index, q, 11) == std::vector<Hit>{{0, 1.0, 1}});
  CHECK(run(*index, q, 10).empty());
  CHECK(run(*index, q, 5 + 3 * 7) == std::vector<Hit>{{0, 1.0, 1}, {1, 1.0, 1}});  // image 1: 5 + 3 x 7
  CHECK(run(*index, q, 5 + 3 * 7 - 1) == std::vector<Hit>{{0, 1.0, 1}});

  // Deep trees over weighted rows: splits may use cue bits; every match stays exact.
  test::SetShape shape;
  shape.images = 8;
  shape.max_keypoints = 60;
  shape.weighted_bits = 30;
  shape.seed = 31;
  const DescriptorSet db = test::random_set(shape);
  auto deep = build("hbst:leaf=3", db);
  std::mt19937_64 rng(31);
  const Planted p = planted(db, 50, 6, rng);
  for (std::uint32_t t : {0U, 6U, 4U * 3U + 6U, 50U}) check_votes_are_real(*deep, db, p, t);
}

TEST_CASE("hbst: save and load round trip", "[hbst]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 9;
  shape.max_keypoints = 100;
  shape.weighted_bits = 10;
  shape.seed = 41;
  DescriptorSet db = test::random_set(shape);
  std::size_t copies = 1;
  while (db.images[copies].size() < 6) ++copies;
  REQUIRE(copies + 1 < db.images.size());
  for (std::size_t k = 0; k < db.images[copies].size(); ++k) {  // an unsplittable leaf
    std::copy_n(db.images[0].descriptors.row(0), db.images[0].descriptors.stride_words(),
                db.images[copies].descriptors.row(k));
    std::copy_n(db.images[0].cue_bits.row(0), db.images[0].cue_bits.stride_words(), db.images[copies].cue_bits.row(k));
  }
  ImageRecord& last = db.images.back();  // 3 descriptors: they leave most leaves as they were
  last.keypoints.resize(3);
  last.descriptors.resize(3);
  last.cue_bits.resize(3);
  auto index = search::create_index("hbst:leaf=5,delta=0.2", db.header);
  for (std::size_t i = 0; i + 1 < db.images.size(); ++i) index->add(db.images[i]);
  index->train();
  index->add(db.images.back());  // saved with a pending (untrained) leaf

  const std::string path = dir.file("a.hbst");
  search::save_index(*index, db.header, 1.5, path);
  const search::LoadedIndex loaded = search::load_index(path);
  REQUIRE(loaded.index->method() == "hbst");
  CHECK(loaded.index->spec() == index->spec());
  CHECK(loaded.index->images() == index->images());
  CHECK(loaded.index->descriptors() == index->descriptors());
  CHECK(loaded.index->stats() == index->stats());
  INFO(index->stats().dump() << " copies in image " << copies);
  CHECK(loaded.index->stats()["unsplittable_leaves"] >= 1);
  std::mt19937_64 rng(41);
  std::vector<Planted> queries;
  for (int k = 0; k < 4; ++k) queries.push_back(planted(db, 50, 10, rng));
  for (const Planted& p : queries)
    for (std::uint32_t t : {0U, 10U, 40U}) REQUIRE(run(*loaded.index, p.query, t) == run(*index, p.query, t));
  // Saving the loaded index gives the same bytes; training both gives the same tree.
  search::save_index(*loaded.index, db.header, 1.5, dir.file("b.hbst"));
  CHECK(test::read_file(dir.file("b.hbst")) == test::read_file(path));
  index->train();
  loaded.index->train();
  CHECK(loaded.index->stats() == index->stats());
  CHECK(split_file(saved(*loaded.index, dir, "c.hbst")).payload == split_file(saved(*index, dir, "d.hbst")).payload);
}

TEST_CASE("hbst: truncated and corrupted index files fail cleanly", "[hbst]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 4;
  shape.max_keypoints = 16;
  shape.seed = 51;
  const DescriptorSet db = test::random_set(shape);
  auto index = build("hbst:leaf=4", db);
  const std::string file = saved(*index, dir);
  const std::string cut = dir.file("cut.hbst");

  // Flips inside descriptor rows that keep the path, or of the splittable flag, still load.
  CHECK(check_damage(file, cut, db, 3, "hbst") > 0);
}

TEST_CASE("hbst: every structural rule of the payload is checked", "[hbst]") {
  test::TempDir dir;
  const Header h = plain_header(100);  // R = 2, bits 100..127 are padding
  auto index = search::create_index("hbst:leaf=2,delta=0.5", h);
  // Image 0: 2 descriptors, image 1: 1 descriptor. With leaf 2 the root splits once on bit 1.
  index->add(record(h, 0, rows_with_bits(100, {{1, 3}, {3}})));
  index->add(record(h, 1, rows_with_bits(100, {{1, 3, 64}})));
  index->train();
  const std::string file = saved(*index, dir);
  const FileParts parts = split_file(file);
  const Tree t = parse_payload(parts.payload);
  REQUIRE(t.nodes.size() >= 3);

  const std::uint64_t b1 = 2, b3 = 8, b64 = 1;  // words of bits 1, 3 and 64
  // A valid payload: split on bit 1; 0-side: {3} (image 0 kp 1); 1-side: leaf with {1,3} and {1,3,64}.
  const auto valid = [&] {
    W w;
    w.put<std::uint32_t>(2).put<std::uint64_t>(3);
    w.put<std::uint8_t>(1).put<std::uint32_t>(1);
    w.put<std::uint8_t>(0).put<std::uint8_t>(1).put<std::uint32_t>(1).entry(0, 1, b3, 0);
    w.put<std::uint8_t>(0).put<std::uint8_t>(1).put<std::uint32_t>(2).entry(0, 0, b1 | b3, 0).entry(1, 0, b1 | b3, b64);
    return w.s;
  };
  const std::string cut = dir.file("bad.hbst");
  const auto load = [&](const std::string& payload) {
    test::write_file(cut, with_payload(parts.before, payload));
    return search::load_index(cut);
  };
  REQUIRE(load(valid()).index->descriptors() == 3);

  const auto rejects = [&](const std::string& payload, const std::string& needle) {
    INFO("expecting: " << needle);
    try {
      load(payload);
      FAIL("loaded");
    } catch (const TruncatedError& e) {
      FAIL("truncated instead: " << e.what());
    } catch (const FormatError& e) {
      const std::string what = e.what();
      CHECK(what.find("hbst payload") != std::string::npos);
      CHECK(what.find(needle) != std::string::npos);
    }
  };
  const auto patch = [](std::string s, std::size_t at, const void* v, std::size_t n) {
    std::memcpy(s.data() + at, v, n);
    return s;
  };
  const std::string v = valid();
  // Offsets in the valid payload: 0 R, 4 M, 12 kind, 13 bit, 17 kind, 18 flag, 19 n, 23 entry (24 B),
  // 47 kind, 48 flag, 49 n, 53 entry, 77 entry.
  const std::uint32_t three = 3, big = 128, one = 1, two = 2, sixty_four = 64;
  const std::uint64_t m5 = 5, m1 = 1, pad = std::uint64_t{1} << 40;
  const std::uint8_t kind7 = 7, flag2 = 2;
  rejects(patch(v, 0, &three, 4), "row words");
  rejects(patch(v, 4, &m5, 8), "the tree ends after");
  rejects(patch(v, 4, &m1, 8), "nodes do not complete the tree");
  rejects(patch(v, 12, &kind7, 1), "unknown node kind");
  rejects(patch(v, 13, &big, 4), "is not below 128");
  rejects(patch(v, 18, &flag2, 1), "splittable flag");
  rejects(patch(v, 23, &two, 4), "image position");
  rejects(patch(v, 27, &two, 4), "keypoint index");
  rejects(patch(v, 57, &one, 4), "is stored twice");  // image 0 kp 0 -> kp 1: a duplicate
  rejects(patch(v, 53 + 8, &b3, 8), "does not follow the path");
  rejects(patch(v, 53 + 16, &pad, 8), "padding bits");
  {
    // Image 1's descriptor listed under image 0: counts no longer match the image table.
    W w;
    w.put<std::uint32_t>(2).put<std::uint64_t>(1).put<std::uint8_t>(0).put<std::uint8_t>(1).put<std::uint32_t>(3);
    w.entry(0, 0, b1 | b3, 0).entry(0, 1, b3, 0).entry(0, 1, b1 | b3, b64);
    rejects(w.s, "stored descriptors");
  }
  {
    // A bit used twice on one path.
    W w;
    w.put<std::uint32_t>(2).put<std::uint64_t>(5).put<std::uint8_t>(1).put<std::uint32_t>(3);
    w.put<std::uint8_t>(1).put<std::uint32_t>(3);
    rejects(w.s + std::string(20, '\0'), "used twice");
  }
  {
    // A split bit of 64 is fine, 127 (padding) would be accepted structurally only if data follows it.
    W w;
    w.put<std::uint32_t>(2).put<std::uint64_t>(3).put<std::uint8_t>(1).put(sixty_four);
    w.put<std::uint8_t>(0).put<std::uint8_t>(1).put<std::uint32_t>(2).entry(0, 0, b1 | b3, 0).entry(0, 1, b3, 0);
    w.put<std::uint8_t>(0).put<std::uint8_t>(0).put<std::uint32_t>(1).entry(1, 0, b1 | b3, b64);
    REQUIRE(load(w.s).index->stats()["unsplittable_leaves"] == 1);
  }
  // Fewer descriptors than the image table says (a leaf count cut to 1 and its entry dropped).
  rejects(patch(v, 49, &m1, 4).substr(0, 77), "stored descriptors");
  // A huge count fails as truncated without allocating it.
  const std::uint32_t huge = 0xFFFFFFF0U;
  test::write_file(cut, with_payload(parts.before, patch(v, 49, &huge, 4)));
  CHECK_THROWS_AS(search::load_index(cut), FormatError);
  const std::uint64_t huge_m = std::uint64_t{1} << 40;
  test::write_file(cut, with_payload(parts.before, patch(v, 4, &huge_m, 8)));
  CHECK_THROWS_AS(search::load_index(cut), FormatError);
}

// Completeness on real ORB descriptors of the corridor reference traversal (needs vpr::features): the
// fraction of the exact (query descriptor, image) matches within the paper's threshold that HBST finds
// when every 5th image is queried against all the others.
TEST_CASE("hbst: completeness against brute force on real ORB descriptors", "[hbst][real]") {
  const Header h = test::orb_header();
  const std::vector<ImageRecord> images = test::orb_records("corridor/ref.txt");
  REQUIRE(images.size() == 111);
  auto index = search::create_index("hbst:leaf=50,delta=0.1", h);
  for (const auto& r : images) index->add(r);
  index->train();
  const std::uint32_t t = search::threshold_from_ratio(0.1, h.augmented_bits());
  std::uint64_t exact = 0, found = 0;
  for (std::size_t qi = 0; qi < images.size(); qi += 5) {
    const ImageRecord& q = images[qi];
    const auto hits = run(*index, q, t);
    for (std::uint32_t p = 0; p < images.size(); ++p) {
      if (p == qi) continue;
      const ImageRecord& r = images[p];
      std::uint32_t e = 0;
      for (std::size_t i = 0; i < q.size(); ++i)
        for (std::size_t j = 0; j < r.size(); ++j)
          if (hamming::distance(q.descriptors.row(i), r.descriptors.row(j), 4) <= t) {
            ++e;
            break;
          }
      const std::uint32_t m = matches_of(hits, p);
      REQUIRE(m <= e);
      exact += e;
      found += m;
    }
  }
  const double completeness = static_cast<double>(found) / static_cast<double>(exact);
  std::cout << "hbst on corridor ORB (threshold " << t << "): found " << found << " of " << exact
            << " exact matches, completeness " << completeness << "\n";
  CHECK(completeness > 0.15);
}

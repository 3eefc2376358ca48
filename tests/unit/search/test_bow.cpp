// Bag of binary words (lib/vpr/search/bow): known answers of every scoring, the vocabulary tree on
// clustered data, determinism over thread counts, both vocabulary formats (round trips, malformed
// input), the index payload (round trip, truncation, corruption), the incremental rule, and ranking
// quality on tests/data/ukbench_first56 with both image scores.
#include <catch2/catch.hpp>

#include <cfloat>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <random>
#include <set>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/bow.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include "../memory_probe.hpp"
#include "real_data.hpp"
#include "search_support.hpp"
#include "testdata.hpp"

using namespace vpr;
using namespace vpr::search::bow;
using vpr::search::Hit;

using namespace vpr::searchtest;

namespace {

// `clusters` random 256-bit centres; `per` members each with up to `noise` flipped bits, in cluster order.
struct Clustered {
  BitMatrix centres{256}, rows{256};
  std::vector<std::size_t> label;
};
Clustered clustered(std::size_t clusters, std::size_t per, std::size_t noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Clustered c;
  c.centres.resize(clusters);
  for (std::size_t j = 0; j < clusters; ++j) test::randomize_row(c.centres, j, rng);
  for (std::size_t j = 0; j < clusters; ++j)
    for (std::size_t m = 0; m < per; ++m) {
      const std::size_t r = c.rows.rows();
      c.rows.resize(r + 1);
      std::copy_n(c.centres.row(j), 4, c.rows.row(r));
      const std::size_t flips = rng() % (noise + 1);
      for (std::size_t f = 0; f < flips; ++f) {
        const std::size_t b = rng() % 256;
        c.rows.set(r, b, !c.rows.get(r, b));
      }
      c.label.push_back(j);
    }
  return c;
}

Vocabulary train_on(const BitMatrix& rows, std::size_t images, std::uint32_t k, std::uint32_t levels, unsigned threads,
                    std::uint64_t seed = 0) {
  const Header h = plain_header();
  const search::Metric m(h);
  std::vector<std::uint64_t> offsets;
  for (std::size_t i = 0; i <= images; ++i) offsets.push_back(rows.rows() * i / images);
  TrainOptions o;
  o.k = k;
  o.levels = levels;
  o.threads = threads;
  o.seed = seed;
  return Vocabulary::train(m, h.layout_string(), rows.data(), rows.rows(), offsets, o);
}

std::string bytes_of(const Vocabulary& v, const std::string& path) {
  v.save(path);
  return test::read_file(path);
}

}  // namespace

TEST_CASE("bow: known answers of every scoring on hand-made vectors", "[bow]") {
  // v and w are L1-normalised: v = {1: .5, 2: .5}, w = {2: .25, 3: .75}.
  const BowVector v{{1, 0.5}, {2, 0.5}}, w{{2, 0.25}, {3, 0.75}};
  // l1: 1 - (|.5 - 0| + |.5 - .25| + |0 - .75|) / 2 = 1 - 1.5 / 2 = 0.25
  CHECK(score(Scoring::l1, v, w) == Approx(0.25));
  // chi2: 2 * (.5 * .25 / (.5 + .25)) = 2 * 0.125 / 0.75 = 1/3
  CHECK(score(Scoring::chi2, v, w) == Approx(1.0 / 3.0));
  // bhattacharyya: sqrt(.5 * .25) = sqrt(0.125) = 0.353553...
  CHECK(score(Scoring::bhattacharyya, v, w) == Approx(0.35355339059));
  // kl: KL = .5 ln(.5 / eps) + .5 ln(.5 / .25) = .5 ln(1 / eps), so exp(-KL) = sqrt(eps) = 1.49e-8
  CHECK(score(Scoring::kl, v, w) == Approx(std::sqrt(DBL_EPSILON)));
  // l2 on L2-normalised vectors a = {1: .6, 2: .8}, b = {2: .6, 3: .8}: a.b = .48,
  // ||a - b||_2 = sqrt(.36 + .04 + .64) = sqrt(1.04); 1 - ||a - b|| / sqrt 2 = 1 - sqrt(.52) = 0.2788897
  const BowVector a{{1, 0.6}, {2, 0.8}}, b{{2, 0.6}, {3, 0.8}};
  CHECK(score(Scoring::l2, a, b) == Approx(1.0 - std::sqrt(0.52)));
  // dot on raw weights: {1: 2, 2: 3} . {2: 4} = 12
  CHECK(score(Scoring::dot, BowVector{{1, 2}, {2, 3}}, BowVector{{2, 4}}) == Approx(12.0));
  // identical vectors score 1 (dot: the squared norm), disjoint ones 0 (kl: eps-like)
  for (Scoring s : {Scoring::l1, Scoring::l2, Scoring::chi2, Scoring::kl, Scoring::bhattacharyya}) {
    BowVector x{{4, 1.0}, {7, 3.0}};
    normalize(x, s);
    CHECK(score(s, x, x) == Approx(1.0));
  }
  CHECK(score(Scoring::l1, v, BowVector{{9, 1.0}}) == 0.0);
  // normalisation: L1 for l1, L2 for l2, none for dot
  BowVector n1{{1, 1.0}, {2, 3.0}}, n2 = n1, n3 = n1;
  normalize(n1, Scoring::l1);
  normalize(n2, Scoring::l2);
  normalize(n3, Scoring::dot);
  CHECK(n1[1].second == Approx(0.75));
  CHECK(n2[1].second == Approx(3.0 / std::sqrt(10.0)));
  CHECK(n3[1].second == 3.0);
}

TEST_CASE("bow: the tree recovers generated clusters", "[bow]") {
  const Clustered c = clustered(8, 100, 8, 7);
  // One level of k = 8: every cluster becomes one word.
  const Vocabulary v = train_on(c.rows, 8, 8, 1, 1);
  const search::Metric m(plain_header());
  CHECK(v.words() == 8);
  std::vector<std::set<std::uint32_t>> words(8);
  for (std::size_t r = 0; r < c.rows.rows(); ++r) words[c.label[r]].insert(v.word(m, c.rows.row(r)));
  std::set<std::uint32_t> all;
  for (const auto& s : words) {
    CHECK(s.size() == 1);
    all.insert(*s.begin());
  }
  CHECK(all.size() == 8);
  // Each centre itself falls in its cluster's word; the leaf's descriptor is the majority = the centre.
  for (std::size_t j = 0; j < 8; ++j) {
    const std::uint32_t wd = v.word(m, c.centres.row(j));
    CHECK(wd == *words[j].begin());
    CHECK(std::equal(c.centres.row(j), c.centres.row(j) + 4, v.descriptor(v.node_of_word(wd))));
  }
  // Deeper tree: the level-1 node is still one per cluster; idf = ln(8 / 1) with one cluster per image.
  const Vocabulary deep = train_on(c.rows, 8, 8, 3, 2);
  std::vector<std::set<std::uint32_t>> top(8);
  for (std::size_t r = 0; r < c.rows.rows(); ++r) {
    std::uint32_t at = 0;
    const std::uint32_t wd = deep.word(m, c.rows.row(r), 1, &at);
    top[c.label[r]].insert(at);
    CHECK(deep.word_weight(wd) == Approx(std::log(8.0)));
  }
  for (const auto& s : top) CHECK(s.size() == 1);
}

TEST_CASE("bow: a node of at most k descriptors is a word (min_split)", "[bow]") {
  // Three random centres, each with two copies one bit apart: 9 distinct rows in 3 tight clusters.
  std::mt19937_64 rng(5);
  BitMatrix centres(256), rows(256);
  centres.resize(3);
  rows.resize(9);
  for (std::size_t j = 0; j < 3; ++j) {
    test::randomize_row(centres, j, rng);
    for (std::size_t m = 0; m < 3; ++m) {
      std::copy_n(centres.row(j), 4, rows.row(3 * j + m));
      if (m > 0) rows.set(3 * j + m, 10 * m, !rows.get(3 * j + m, 10 * m));
    }
  }
  const Header h = plain_header();
  const search::Metric m(h);
  const std::vector<std::uint64_t> offsets{0, 3, 6, 9};
  TrainOptions o;
  o.k = 3;
  o.levels = 3;
  // Default (min_split = k + 1): the root splits into the clusters, each of 3 <= k rows stays a word.
  const Vocabulary v = Vocabulary::train(m, h.layout_string(), rows.data(), rows.rows(), offsets, o);
  CHECK(v.words() == 3);
  CHECK(v.nodes() == 4);
  std::set<std::uint32_t> words;
  for (std::size_t j = 0; j < 3; ++j) {
    const std::uint32_t w = v.word(m, rows.row(3 * j));
    for (std::size_t r = 1; r < 3; ++r) CHECK(v.word(m, rows.row(3 * j + r)) == w);
    CHECK(v.word_weight(w) == Approx(std::log(3.0)));  // one image of 3 holds each word
    words.insert(w);
  }
  CHECK(words.size() == 3);
  // min_split = 2 (split down to single rows, as DBoW2 does): every row is its own word.
  o.min_split = 2;
  const Vocabulary fine = Vocabulary::train(m, h.layout_string(), rows.data(), rows.rows(), offsets, o);
  CHECK(fine.words() == 9);
  std::set<std::uint32_t> each;
  for (std::size_t r = 0; r < 9; ++r) each.insert(fine.word(m, rows.row(r)));
  CHECK(each.size() == 9);
}

TEST_CASE("bow: training is deterministic for a seed and any thread count", "[bow]") {
  test::TempDir dir;
  const Clustered c = clustered(40, 1000, 30, 11);  // 40000 rows: the root is clustered with inner parallelism
  const Vocabulary v1 = train_on(c.rows, 40, 10, 3, 1, 5);
  const Vocabulary v2 = train_on(c.rows, 40, 10, 3, 2, 5);
  CHECK(v1 == v2);
  CHECK(bytes_of(v1, dir.file("a.voc")) == bytes_of(v2, dir.file("b.voc")));
  const Vocabulary v3 = train_on(c.rows, 40, 10, 3, 2, 6);
  CHECK(!(v1 == v3));
}

TEST_CASE("bow: binary vocabulary round trip and malformed files", "[bow]") {
  test::TempDir dir;
  const Header h = plain_header();
  const search::Metric m(h);
  const Clustered c = clustered(20, 50, 20, 3);
  const Vocabulary v = train_on(c.rows, 10, 5, 3, 1);
  const std::string path = dir.file("v.voc");
  v.save(path);
  CHECK(Vocabulary::load(path, m, h.layout_string()) == v);
  const std::string bytes = test::read_file(path);
  // Truncated anywhere: an error (truncated, or a bad structure).
  for (std::size_t cut : {std::size_t{4}, std::size_t{30}, bytes.size() / 2, bytes.size() - 1}) {
    test::write_file(path, bytes.substr(0, cut));
    CHECK_THROWS_AS(Vocabulary::load(path, m, h.layout_string()), FormatError);
  }
  // A flipped descriptor bit: the CRC catches it.
  std::string flipped = bytes;
  flipped[bytes.size() - 10] = static_cast<char>(flipped[bytes.size() - 10] ^ 0x10);
  test::write_file(path, flipped);
  CHECK_THROWS_WITH(Vocabulary::load(path, m, h.layout_string()), Catch::Contains("CRC"));
  // Version 1.0 (no trained-on count after the layout) reads with the count 0.
  CHECK(v.trained_on() == c.rows.rows());
  const std::size_t count_at = 32 + h.layout_string().size();
  std::string v1 = bytes.substr(0, count_at) + bytes.substr(count_at + 8, bytes.size() - count_at - 12);
  v1[8] = 1;
  const std::uint32_t crc1 = io::crc32_update(0, v1.data(), v1.size());
  v1.append(reinterpret_cast<const char*>(&crc1), 4);
  test::write_file(path, v1);
  const Vocabulary old = Vocabulary::load(path, m, h.layout_string());
  CHECK(old.trained_on() == 0);
  CHECK(old.nodes() == v.nodes());
  CHECK(old.word_weight(0) == v.word_weight(0));
  // A newer major version.
  std::string newer = bytes;
  newer[8] = 3;
  test::write_file(path, newer);
  CHECK_THROWS_AS(Vocabulary::load(path, m, h.layout_string()), VersionError);
  // Another layout is refused naming both.
  test::write_file(path, bytes);
  const Header other = plain_header(512);
  CHECK_THROWS_WITH(Vocabulary::load(path, search::Metric(other), other.layout_string()),
                    Catch::Contains(h.layout_string()) && Catch::Contains(other.layout_string()));
}

TEST_CASE("bow: ORB-SLAM text vocabulary import, export and errors", "[bow]") {
  test::TempDir dir;
  const Header h = plain_header();
  const search::Metric m(h);
  // k = 2, L = 2, scoring 0 (L1), weighting 0 (tf-idf). Nodes in DBoW2's order: 1, 2 under the root;
  // 3, 4 under 1; 5 under 2. Descriptors: node n has byte 0 = n * 16 and the rest 0 (node 2: all 255).
  const auto line = [](int parent, int leaf, int b0, int rest, const std::string& w) {
    std::ostringstream s;
    s << parent << ' ' << leaf << ' ' << b0;
    for (int i = 1; i < 32; ++i) s << ' ' << rest;
    s << ' ' << w << '\n';
    return s.str();
  };
  const std::string text = "2 2 0 0\n" + line(0, 0, 16, 0, "0") + line(0, 0, 255, 255, "0") + line(1, 1, 48, 0, "0.5") +
                           line(1, 1, 64, 0, "1.25") + line(2, 1, 80, 255, "2");
  const std::string path = dir.file("voc.txt");
  test::write_file(path, text);
  const Vocabulary v = Vocabulary::load(path, m, h.layout_string());
  CHECK(v.k() == 2);
  CHECK(v.levels() == 2);
  CHECK(v.scoring() == Scoring::l1);
  CHECK(v.weighting() == Weighting::tfidf);
  CHECK(v.nodes() == 6);
  CHECK(v.words() == 3);
  // Breadth-first: words are nodes 3, 4 (under 1) and 5 (under 2) with their weights.
  CHECK(v.word_weight(0) == 0.5);
  CHECK(v.word_weight(1) == 1.25);
  CHECK(v.word_weight(2) == 2.0);
  BitMatrix q(256, 1);
  q.row(0)[0] = 64;  // byte 0 = 64: nearest node 1 (16) then node 4 (64)
  CHECK(v.word(m, q.row(0)) == 1);
  // Export and re-import: the same vocabulary.
  std::ostringstream out;
  v.write_text(out, m);
  vpr::io::ByteSource in(vpr::io::ByteSource::InMemory{}, out.str(), "exported");
  CHECK(Vocabulary::read_text(in, m, h.layout_string()) == v);
  // Binary round trip of the imported vocabulary.
  v.save(dir.file("voc.bin"));
  CHECK(Vocabulary::load(dir.file("voc.bin"), m, h.layout_string()) == v);

  const auto fails = [&](const std::string& body, const std::string& what) {
    test::write_file(path, body);
    CHECK_THROWS_WITH(Vocabulary::load(path, m, h.layout_string()), Catch::Contains(what));
  };
  fails("", ":1: empty file");
  fails("2 2 0\n", ":1: header has 3 fields");
  fails("2 2 9 0\n" + line(0, 1, 1, 1, "0"), ":1: scoring '9'");
  fails("2 2 0 0\n" + line(0, 0, 16, 0, "0") + "1 1 3 4\n", ":3: node has 1 descriptor bytes");
  fails("2 2 0 0\n" + line(0, 1, 16, 0, "0") + line(1, 1, 16, 0, "0"), ":3: parent 1 (line 2) is a leaf");
  fails("2 2 0 0\n" + line(0, 1, 300, 0, "0"), ":2: descriptor byte '300'");
  fails("2 2 0 0\n" + line(5, 1, 3, 0, "0"), ":2: parent '5'");
  fails("2 2 0 0\n" + line(0, 1, 3, 0, "x"), ":2: weight 'x'");
  fails("2 1 0 0\n" + line(0, 0, 3, 0, "0") + line(1, 1, 3, 0, "0"), ":3: node at depth 2");
  fails("2 2 0 0\n" + line(0, 0, 3, 0, "0"), ":2: node 1 is not a leaf but has no children");
  // Lines are bounded (formats/vocabulary.md sec. 3): a 2 MiB line fails at 1 MiB, naming it.
  fails("2 2 0 0\n" + std::string(2 << 20, '7') + "\n", ": line 2: the line is longer than 1048576 bytes");
  fails("2 2 0 0\n" + line(0, 1, 3, 0, "+1"), ":2: weight '+1'");
  // A 128-bit text vocabulary for a 256-bit layout: refused naming both widths.
  std::string narrow = "2 1 0 0\n0 1";
  for (int i = 0; i < 16; ++i) narrow += " 7";
  narrow += " 1\n";
  fails(narrow, "128-bit descriptors");
}

TEST_CASE("bow: the inverted index gives exactly score() of the transformed vectors", "[bow]") {
  const Header h = plain_header();
  const search::Metric m(h);
  const Clustered c = clustered(30, 40, 40, 21);
  // 12 images of 100 rows drawn from the clusters.
  std::mt19937_64 rng(4);
  std::vector<ImageRecord> imgs;
  for (std::size_t i = 0; i < 12; ++i) {
    BitMatrix d(256, 100);
    for (std::size_t r = 0; r < 100; ++r) std::copy_n(c.rows.row(rng() % c.rows.rows()), 4, d.row(r));
    imgs.push_back(record(h, i, d));
  }
  for (const char* sc : {"l1", "l2", "chi2", "kl", "bhattacharyya", "dot"})
    for (const char* wt : {"tfidf", "tf", "idf", "binary"}) {
      auto index = search::create_index(std::string("bow:k=6,levels=3,scoring=") + sc + ",weighting=" + wt, h);
      for (std::size_t i = 0; i < 11; ++i) index->add(imgs[i]);
      index->train();
      // The vocabulary the index trained, reproduced here.
      BitMatrix all(256);
      std::vector<std::uint64_t> offsets{0};
      for (std::size_t i = 0; i < 11; ++i) {
        for (std::size_t r = 0; r < 100; ++r) {
          all.resize(all.rows() + 1);
          std::copy_n(imgs[i].descriptors.row(r), 4, all.row(all.rows() - 1));
        }
        offsets.push_back(all.rows());
      }
      TrainOptions o;
      o.k = 6;
      o.levels = 3;
      const Vocabulary v = Vocabulary::train(m, h.layout_string(), all.data(), all.rows(), offsets, o);
      BowVector qv;
      v.transform(m, imgs[11].descriptors.data(), 100, parse_weighting(wt), parse_scoring(sc), qv);
      search::QueryOptions qo;
      const auto hits = index->query(imgs[11], qo);
      std::size_t positive = 0;
      for (std::size_t i = 0; i < 11; ++i) {
        BowVector dv;
        v.transform(m, imgs[i].descriptors.data(), 100, parse_weighting(wt), parse_scoring(sc), dv);
        const double expect = score(parse_scoring(sc), qv, dv);
        double got = 0;
        for (const Hit& hh : hits)
          if (hh.image == i) got = hh.score;
        INFO(sc << " " << wt << " image " << i);
        CHECK(got == Approx(expect).margin(1e-12));
        if (expect > 0) ++positive;
      }
      CHECK(hits.size() == positive);
    }
}

TEST_CASE("bow: index save/load round trip, self-contained, truncation and corruption", "[bow]") {
  test::TempDir dir;
  const Header h = plain_header();
  const Clustered c = clustered(16, 60, 30, 9);
  std::vector<ImageRecord> imgs;
  for (std::size_t i = 0; i < 16; ++i) {
    BitMatrix d(256, 60);
    std::copy_n(c.rows.row(i * 60), 60 * 4, d.row(0));
    imgs.push_back(record(h, i, d));
  }
  // A vocabulary file first, then an index using it; the file is deleted before loading the index.
  const Vocabulary voc = train_on(c.rows, 16, 8, 3, 1);
  const std::string vpath = dir.file("db.voc");
  voc.save(vpath);
  for (const std::string& spec : {std::string("bow:k=8,levels=3"), "bow:vocabulary=" + vpath}) {
    auto index = search::create_index(spec, h);
    for (const auto& r : imgs) index->add(r);
    index->train();
    const std::string ipath = dir.file("db.vpri");
    search::save_index(*index, h, 0.0, ipath);
    const std::string saved = test::read_file(ipath);
    std::filesystem::rename(vpath, vpath + ".away");
    const search::LoadedIndex loaded = search::load_index(ipath);
    std::filesystem::rename(vpath + ".away", vpath);
    CHECK(loaded.index->spec() == index->spec());
    CHECK(loaded.index->stats() == index->stats());
    search::QueryOptions o;
    o.threshold = 40;
    for (const char* score : {"vocabulary", "associations"}) {
      o.score = score;
      for (std::size_t q = 0; q < 16; q += 5) {
        auto a = index->query(imgs[q], o), b = loaded.index->query(imgs[q], o);
        search::rank_hits(a, 0);
        search::rank_hits(b, 0);
        CHECK(a == b);
        REQUIRE(!a.empty());
        CHECK(a.front().image == q);
      }
    }
    for (std::size_t cut : {saved.size() - 1, saved.size() - 20, saved.size() / 2}) {
      test::write_file(ipath, saved.substr(0, cut));
      CHECK_THROWS_AS(search::load_index(ipath), FormatError);
    }
    std::string flipped = saved;
    flipped[saved.size() - 100] = static_cast<char>(flipped[saved.size() - 100] ^ 0x01);
    test::write_file(ipath, flipped);
    CHECK_THROWS_AS(search::load_index(ipath), FormatError);
  }
}

TEST_CASE("bow: incremental rule: trained at the first train(), rebuilt when the descriptors double", "[bow]") {
  const Header h = plain_header();
  const Clustered c = clustered(16, 60, 30, 9);
  // The descriptors each vocabulary was trained on after each of `images` add + train (image i: cluster i).
  const auto schedule = [&](search::Index& index, std::size_t images) {
    std::vector<std::uint64_t> trained;
    for (std::size_t i = 0; i < images; ++i) {
      BitMatrix d(256, 60);
      std::copy_n(c.rows.row(i * 60), 60 * 4, d.row(0));
      index.add(record(h, i, d));
      index.train();
      trained.push_back(index.stats().at("trained_on_descriptors").get<std::uint64_t>());
    }
    return trained;
  };
  auto index = search::create_index("bow:k=4,levels=3", h);
  search::QueryOptions o;
  CHECK(index->query(record(h, 99, c.centres), o).empty());  // nothing yet
  CHECK(schedule(*index, 16) ==
        std::vector<std::uint64_t>{60, 120, 120, 240, 240, 240, 240, 480, 480, 480, 480, 480, 480, 480, 480, 960});
  CHECK(index->stats().at("vocabulary_source") == "database");
  // `retrain` is the growth that rebuilds the vocabulary.
  auto slow = search::create_index("bow:k=4,levels=3,retrain=1.5", h);
  CHECK(schedule(*slow, 8) == std::vector<std::uint64_t>{60, 120, 180, 180, 300, 300, 300, 480});
  CHECK_THROWS_AS(search::create_index("bow:retrain=1", h), UsageError);
  CHECK_THROWS_AS(search::create_index("bow:min_train=some", h), UsageError);
  // An index file written before min_train existed keeps its scores: it reads with min_train 0.
  CHECK(search::check_params(search::method("bow"), nlohmann::json::object(), "old.vpri")["min_train"] == 0);
  CHECK(search::parse_method_spec("bow", "--method").second["min_train"] == "auto");
  CHECK_THROWS_AS(search::create_index("bow:scoring=cosine", h), UsageError);
  CHECK_THROWS_AS(index->query(record(h, 99, c.centres), search::QueryOptions{0, "matches"}), UsageError);
}

// A vocabulary trained on n < min_train database descriptors scales its vocabulary scores by
// n / min_train (the incremental protocol's early, coarse vocabularies); rankings, associations and
// vocabularies from files are not scaled.
TEST_CASE("bow: vocabulary scores of a vocabulary trained on fewer than min_train descriptors", "[bow]") {
  test::TempDir dir;
  const Header h = plain_header();
  const Clustered c = clustered(8, 60, 30, 9);
  std::vector<ImageRecord> imgs;  // image i: half of cluster i, half of cluster i + 1
  for (std::size_t i = 0; i < 8; ++i) {
    BitMatrix d(256, 60);
    std::copy_n(c.rows.row(i * 60), 30 * 4, d.row(0));
    std::copy_n(c.rows.row((i + 1) % 8 * 60 + 30), 30 * 4, d.row(30));
    imgs.push_back(record(h, i, d));
  }
  const std::string vpath = dir.file("v.voc");
  train_on(c.rows, 8, 4, 3, 1).save(vpath);
  const auto build = [&](const std::string& spec) {
    auto index = search::create_index(spec, h);
    for (const auto& r : imgs) index->add(r);
    index->train();
    return index;
  };
  // 480 descriptors; auto = k^(levels-1) = 16 for k=4, levels=3.
  const auto full = build("bow:k=4,levels=3,min_train=0");
  for (const auto& [spec, factor] :
       std::vector<std::pair<std::string, double>>{{"bow:k=4,levels=3", 1.0},
                                                   {"bow:k=4,levels=3,min_train=480", 1.0},
                                                   {"bow:k=4,levels=3,min_train=960", 0.5},
                                                   {"bow:k=4,levels=3,min_train=4800", 0.1}}) {
    INFO(spec);
    const auto index = build(spec);
    for (const char* score : {"vocabulary", "associations"}) {
      search::QueryOptions o;
      o.score = score;
      o.threshold = 40;
      auto want = full->query(imgs[2], o), got = index->query(imgs[2], o);
      search::rank_hits(want, 0);
      search::rank_hits(got, 0);
      REQUIRE(got.size() == want.size());
      REQUIRE(want.size() > 1);
      CHECK(got.front().image == 2);
      const double f = std::string(score) == "vocabulary" ? factor : 1.0;
      for (std::size_t i = 0; i < got.size(); ++i) {
        CHECK(got[i].image == want[i].image);
        CHECK(got[i].matches == want[i].matches);
        CHECK(got[i].score == Approx(f * want[i].score).epsilon(1e-12));
      }
    }
  }
  // A vocabulary file records the descriptors it was trained on (480) and is scaled by the same rule.
  const auto plain = build("bow:vocabulary=" + vpath + ",min_train=0");
  const auto scaled = build("bow:vocabulary=" + vpath + ",min_train=4800");
  const auto want = plain->query(imgs[2], {}), got = scaled->query(imgs[2], {});
  REQUIRE(got.size() == want.size());
  REQUIRE(!want.empty());
  for (std::size_t i = 0; i < got.size(); ++i) CHECK(got[i].score == Approx(0.1 * want[i].score).epsilon(1e-12));
}

// One meaning per score: the vocabulary an index trains in place, saved to a file and loaded by
// another index (as vpr-index --train-vocabulary and bow:vocabulary=FILE do), gives the same scores,
// the min_train scaling included; an index file saved and loaded keeps them too.
TEST_CASE("bow: a vocabulary trained in place and the same one loaded from its file score alike", "[bow]") {
  test::TempDir dir;
  const Header h = plain_header();
  const Clustered c = clustered(8, 60, 30, 9);
  std::vector<ImageRecord> imgs;
  for (std::size_t i = 0; i < 8; ++i) {
    BitMatrix d(256, 60);
    std::copy_n(c.rows.row(i * 60), 60 * 4, d.row(0));
    imgs.push_back(record(h, i, d));
  }
  const std::string vpath = dir.file("v.voc");
  const Vocabulary v = train_on(c.rows, 8, 4, 3, 1);
  CHECK(v.trained_on() == 480);
  v.save(vpath);
  const search::Metric m(h);
  CHECK(Vocabulary::load(vpath, m, h.layout_string()) == v);
  const auto build = [&](const std::string& spec) {
    auto index = search::create_index(spec, h);
    for (const auto& r : imgs) index->add(r);
    index->train();
    return index;
  };
  for (const char* min_train : {"auto", "960", "0"}) {
    INFO(min_train);
    const auto in_place = build(std::string("bow:k=4,levels=3,min_train=") + min_train);
    const auto from_file = build("bow:k=4,levels=3,vocabulary=" + vpath + ",min_train=" + min_train);
    const std::string saved = dir.file(std::string("i-") + min_train + ".vpri");
    search::save_index(*from_file, h, 0.0, saved);
    const auto reloaded = search::load_index(saved).index;
    for (std::size_t q = 0; q < imgs.size(); ++q) {
      const auto want = in_place->query(imgs[q], {});
      REQUIRE(!want.empty());
      CHECK(from_file->query(imgs[q], {}) == want);
      CHECK(reloaded->query(imgs[q], {}) == want);
    }
  }
  // At min_train=960 the scores are halved (480 of 960): the scaling is applied, not skipped.
  const auto halved = build("bow:k=4,levels=3,vocabulary=" + vpath + ",min_train=960");
  const auto full = build("bow:k=4,levels=3,vocabulary=" + vpath + ",min_train=0");
  CHECK(halved->query(imgs[0], {}).front().score == Approx(0.5 * full->query(imgs[0], {}).front().score));
}

// Ranking quality on UKBench's first 56 images (14 objects x 4 views), every image as the query
// against the others (itself excluded), ground truth = the same group of 4.
TEST_CASE("bow: ranking quality on ukbench_first56", "[bow][real]") {
  const Header h = test::orb_header();
  std::vector<std::string> names;
  for (int i = 0; i < 56; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "images/ukbench%05d.jpg", i);
    names.emplace_back(name);
  }
  const std::vector<ImageRecord> images = test::orb_records("ukbench_first56", names);
  const auto evaluate = [&](const std::string& spec, const std::string& score, std::uint32_t threshold) {
    auto index = search::create_index(spec, h);
    for (const auto& r : images) index->add(r);
    index->train({2, nullptr});
    double map = 0, ns = 0;
    search::QueryOptions o;
    o.score = score;
    o.threshold = threshold;
    for (std::uint32_t q = 0; q < 56; ++q) {
      auto hits = index->query(images[q], o);
      search::rank_hits(hits, 0);
      // Philbin's AP over the ranked list without the query; unlisted images come last (no credit).
      double ap = 0, recall = 0, precision = 1;
      std::size_t rank = 0, found = 0, top4 = 0;
      for (const Hit& hh : hits) {
        if (hh.image == q) continue;
        const bool good = hh.image / 4 == q / 4;
        if (good) ++found;
        if (rank < 4 && good) ++top4;
        const double r2 = static_cast<double>(found) / 3.0,
                     p2 = static_cast<double>(found) / static_cast<double>(rank + 1);
        ap += (r2 - recall) * (precision + p2) / 2;
        recall = r2;
        precision = p2;
        ++rank;
      }
      map += ap;
      ns += static_cast<double>(top4) + 1.0;  // N-S score counts the query itself (in the database)
    }
    map /= 56;
    ns /= 56;
    std::cout << "bow on ukbench_first56 (" << spec << ", score " << score << "): mAP " << map << ", N-S score " << ns
              << " (chance mAP about 0.06)\n";
    return map;
  };
  CHECK(evaluate("bow", "vocabulary", 0) > 0.85);     // 0.54 before a node of <= k descriptors stayed a word
  CHECK(evaluate("bow", "associations", 50) > 0.85);  // 0.66 before
}

// formats/vocabulary.md sec. 2: the node count never allocates more than the file holds.
TEST_CASE("bow: a tiny vocabulary declaring 2^32 - 2 nodes fails as truncated in bounded memory", "[bow][limits]") {
  test::TempDir dir;
  const Header h = plain_header();
  const search::Metric m(h);
  const Clustered c = clustered(20, 50, 20, 3);
  const std::string path = dir.file("v.voc");
  train_on(c.rows, 10, 5, 3, 1).save(path);
  std::string bytes = test::read_file(path);
  std::uint32_t layout_length = 0;
  std::memcpy(&layout_length, bytes.data() + 28, 4);
  const std::size_t count_at = 32 + layout_length;
  const std::uint64_t huge = 0xFFFFFFFEULL;
  std::memcpy(bytes.data() + count_at, &huge, 8);
  test::write_file(path, bytes.substr(0, count_at + 8 + 40));
  const auto probe = test::probe_memory([&] { Vocabulary::load(path, m, h.layout_string()); });
  CHECK(probe.outcome == test::MemoryProbe::Outcome::vpr_error);
  CHECK_THAT(probe.message, Catch::Contains("truncated") && Catch::Contains("parents"));
  if (test::kMemoryMeasurable) CHECK(probe.peak_growth < (8U << 20));
}

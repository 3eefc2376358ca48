// Multi-index hashing (lib/vpr/search/mih) is exact: its rankings equal bf's for every width, cue
// mode, threshold (0, small, 10%, near D/2), score, kernel, thread count and image limit, with ties,
// empty images and queries without a match; incrementally built (auto re-picks M as the database
// doubles) and after a save and load; on real ORB descriptors. Also the substring radii's budget,
// the parameter and the payload of formats/index.md sec. 4.5.
#include <catch2/catch.hpp>

#include <cstring>
#include <numeric>
#include <random>
#include <set>
#include <tuple>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/mih/mih.hpp>
#include <vpr/search/registry.hpp>

#include "real_data.hpp"
#include "search_support.hpp"
#include "testdata.hpp"

using namespace vpr;
using namespace vpr::searchtest;

namespace {

// Every score of `mih` equals bf's on q at every threshold of `thresholds`; returns the number of
// matches bf found (so that a test can show it compared something).
std::uint64_t check_equal(const search::Index& bf, const search::Index& mih, const ImageRecord& q,
                          const std::vector<std::uint32_t>& thresholds, unsigned threads = 1,
                          std::size_t limit = SIZE_MAX) {
  std::uint64_t matches = 0;
  for (std::uint32_t t : thresholds)
    for (const char* score : {"mutual", "nearest"}) {
      INFO("threshold " << t << " score " << score << " threads " << threads << " limit " << limit);
      const auto want = ranked(bf, q, t, score, 1, limit);
      REQUIRE(ranked(mih, q, t, score, threads, limit) == want);
      for (const Hit& h : want) matches += h.matches;
    }
  return matches;
}

// T = 0, small, 10% (the paper's), near D/2.
std::vector<std::uint32_t> thresholds_for(std::uint64_t bits) {
  return {0, static_cast<std::uint32_t>(bits / 40), search::threshold_from_ratio(0.1, bits),
          static_cast<std::uint32_t>(bits / 2 - 1)};
}

}  // namespace

TEST_CASE("mih: registry entry, parameter, substrings and radii", "[mih]") {
  const Header h = plain_header();
  auto index = search::create_index("mih", h);
  CHECK(index->method() == "mih");
  CHECK(index->spec() == "mih:substrings=auto");
  CHECK(index->scores() == std::vector<std::string>{"mutual", "nearest"});
  CHECK(search::create_index("mih:substrings=4", h)->stats()["substrings"] == 4);
  CHECK(search::create_index("mih:substrings=256", h)->stats()["substrings"] == 256);
  CHECK(search::create_index("mih:substrings=12", h)->spec() == "mih:substrings=12");
  // Substrings have 1 to 64 bits: a count outside [ceil(D / 64), D] is taken to the nearest end.
  CHECK(search::create_index("mih:substrings=3", h)->stats()["substrings"] == 4);
  CHECK(search::create_index("mih:substrings=3", h)->spec() == "mih:substrings=3");
  CHECK(search::create_index("mih:substrings=300", h)->stats()["substrings"] == 256);
  for (const char* bad : {"mih:substrings=0", "mih:substrings=65537", "mih:substrings=x", "mih:substrings=",
                          "mih:substrings=-1", "mih:substrings=2.5", "mih:substrings=Auto", "mih:m=3"}) {
    INFO(bad);
    CHECK_THROWS_AS(search::create_index(bad, h), UsageError);
  }
  CHECK(search::methods_help().find("mih:substrings=auto") != std::string::npos);
  search::QueryOptions o;
  o.score = "votes";
  CHECK_THROWS_AS(index->query(record(h, 0, BitMatrix(256, 1)), o), UsageError);

  // Widths cover the bits, the wider first; the radii spend exactly T + 1 (so sum(r_i + 1) > T),
  // each at most its width, the larger ones on the wider substrings.
  for (std::uint32_t bits : {8U, 64U, 100U, 256U, 257U, 1024U})
    for (std::uint32_t m : {1U, 3U, 7U, 16U}) {
      if (m > bits || (bits + 63) / 64 > m) continue;
      const auto w = search::mih::substring_widths(bits, m);
      REQUIRE(w.size() == m);
      CHECK(std::accumulate(w.begin(), w.end(), 0U) == bits);
      CHECK(std::is_sorted(w.rbegin(), w.rend()));
      CHECK(w.front() - w.back() <= 1);
      for (std::uint32_t t : {0U, 1U, 5U, 24U, 100U}) {
        const auto r = search::mih::substring_radii(w, t);
        std::int64_t spent = 0;
        for (std::size_t i = 0; i < m; ++i) {
          CHECK(r[i] >= -1);
          CHECK(r[i] <= static_cast<int>(w[i]));
          if (i > 0) CHECK(r[i] <= r[i - 1]);
          spent += r[i] + 1;
        }
        if (t < bits) CHECK(spent == t + 1);  // no radius capped at its width
      }
    }
  CHECK(search::mih::substring_radii({20, 20, 20}, 24) == std::vector<int>{8, 7, 7});
  CHECK(search::mih::substring_radii({20, 20, 20}, 1) == std::vector<int>{0, 0, -1});
  // auto: substrings of about log2(N) + 3 bits, at least 16, at most 64.
  CHECK(search::mih::auto_substrings(256, 1000) == 16);
  CHECK(search::mih::auto_substrings(256, 454000) == 12);
  CHECK(search::mih::auto_substrings(256, 1U << 20) == 11);
  CHECK(search::mih::auto_substrings(1024, 10) == 64);
  CHECK(search::mih::auto_substrings(64, 10) == 4);
  CHECK(search::mih::auto_substrings(8, 10) == 1);
}

TEST_CASE("mih: rankings equal bf's for widths 64 to 1024 and every kernel", "[mih]") {
  const std::string before = hamming::active().name;
  for (const hamming::Kernel* k : hamming::compiled()) {
    if (!hamming::supported(*k)) continue;
    hamming::select(k->name);
    for (std::uint32_t bits : {64U, 100U, 256U, 257U, 512U, 1024U}) {
      INFO("kernel " << k->name << " bits " << bits);
      const auto db = test::random_set({bits, 0, 0, 0, 0, 9, 40, bits});  // image sizes 0..40: some empty
      const auto bf = build("bf", db);
      std::mt19937_64 rng(bits);
      const Planted p = planted(db, 37, bits / 16, rng);
      for (const char* spec : {"mih", "mih:substrings=16"}) {
        INFO(spec);
        const auto mih = build(spec, db);
        check_equal(*bf, *mih, p.query, thresholds_for(bits));
      }
    }
  }
  hamming::select(before);
}

TEST_CASE("mih: wide substrings, their low bits packed above the ids or kept apart", "[mih]") {
  // 64-bit descriptors, about 180 rows (8-bit ids): one 64-bit substring keeps its low bits apart,
  // two of 32 and three of 21-22 pack them above the ids (more than a byte: the cells are sorted),
  // eight of 8 pack them through the counting sort.
  const auto db = test::random_set({64, 0, 0, 0, 0, 9, 40, 3});
  const auto bf = build("bf", db);
  std::mt19937_64 rng(4);
  for (const auto& [spec, packed, thresholds] :
       std::vector<std::tuple<std::string, bool, std::vector<std::uint32_t>>>{
           {"mih:substrings=1", false, {0, 1, 2, 3}},
           {"mih:substrings=2", true, {0, 1, 3, 6}},
           {"mih:substrings=3", true, {0, 2, 6, 9}},
           {"mih:substrings=8", true, {0, 6, 12, 20}}}) {
    INFO(spec);
    const auto mih = build(spec, db);
    const nlohmann::json stats = mih->stats();
    REQUIRE(stats["rows_in_tables"] == mih->descriptors());
    for (const auto& p : stats["packed"]) CHECK(p.get<bool>() == packed);
    for (int trial = 0; trial < 3; ++trial) {
      const Planted p = planted(db, 20, 3, rng);
      check_equal(*bf, *mih, p.query, thresholds);
    }
  }
}

TEST_CASE("mih: ties, empty images and queries, no match, threads and the limit", "[mih]") {
  // 16-bit descriptors with few set bits: many equal distances, duplicate rows on both sides.
  std::mt19937_64 rng(5);
  const Header h = plain_header(16);
  DescriptorSet db;
  db.header = h;
  for (std::uint64_t img = 0; img < 6; ++img) {
    std::vector<std::vector<std::uint32_t>> bits;
    for (std::size_t r = 0; r < (img == 2 ? 0 : 30); ++r)
      bits.push_back({static_cast<std::uint32_t>(rng() % 16), static_cast<std::uint32_t>(rng() % 16)});
    db.images.push_back(record(h, img, rows_with_bits(16, bits)));
  }
  const auto bf = build("bf", db);
  for (const char* spec : {"mih", "mih:substrings=1", "mih:substrings=5", "mih:substrings=16"}) {
    INFO(spec);
    const auto mih = build(spec, db);
    for (int trial = 0; trial < 10; ++trial) {
      std::vector<std::vector<std::uint32_t>> bits;
      for (std::size_t r = 0; r < 25; ++r) bits.push_back({static_cast<std::uint32_t>(rng() % 16)});
      bits.push_back(bits.front());  // a duplicate query descriptor
      const ImageRecord q = record(h, 100, rows_with_bits(16, bits));
      for (unsigned threads : {1U, 3U})
        for (std::size_t limit : {std::size_t{0}, std::size_t{3}, SIZE_MAX})
          check_equal(*bf, *mih, q, {0, 1, 2, 3, 7, 16}, threads, limit);
    }
    // No match at T = 0 (a string no row has), an empty query: nothing.
    const ImageRecord none = record(h, 101, rows_with_bits(16, {{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11}}));
    CHECK(ranked(*mih, none, 0, "mutual").empty());
    CHECK(ranked(*mih, ImageRecord::empty_for(h), 16, "mutual").empty());
  }
  // Many threads over a larger query.
  const auto big = test::random_set({256, 0, 0, 0, 0, 12, 60, 5});
  const auto bf2 = build("bf", big);
  const auto mih2 = build("mih", big);
  std::mt19937_64 r2(9);
  const Planted p = planted(big, 90, 12, r2);
  for (unsigned threads : {2U, 8U}) check_equal(*bf2, *mih2, p.query, {24}, threads);
}

TEST_CASE("mih: cues in append and weighted mode", "[mih]") {
  // Append mode: the copies are part of the descriptor string; weighted mode: d + W * d_cue, the
  // substrings bound the descriptor part from below.
  for (const test::SetShape& shape :
       {test::SetShape{256, 18, 2, 0, 0, 8, 40, 3}, test::SetShape{128, 0, 0, 10, 0, 8, 40, 4},
        test::SetShape{256, 18, 2, 10, 0, 8, 40, 6}}) {
    const auto db = test::random_set(shape);
    INFO("descriptor bits " << db.header.descriptor_bits << " weighted cue bits " << db.header.cue_bits);
    const auto bf = build("bf", db);
    const auto mih = build("mih", db);
    std::mt19937_64 rng(shape.seed);
    std::uint64_t matches = 0;
    for (int trial = 0; trial < 2; ++trial) {
      const Planted p = planted(db, 30, 8, rng);
      matches += check_equal(*bf, *mih, p.query, thresholds_for(db.header.augmented_bits()));
    }
    CHECK(matches > 30);
  }
}

TEST_CASE("mih: built incrementally and loaded from a file it answers as bf", "[mih]") {
  test::TempDir dir;
  const auto db = test::random_set({256, 0, 0, 0, 0, 24, 60, 8});
  auto bf = search::create_index("bf", db.header);
  auto mih = search::create_index("mih", db.header);
  auto fixed = search::create_index("mih:substrings=12", db.header);
  std::mt19937_64 rng(2);
  std::set<std::uint64_t> substrings;
  for (std::size_t k = 0; k < db.images.size(); ++k) {
    bf->add(db.images[k]);
    mih->add(db.images[k]);
    fixed->add(db.images[k]);
    if (k % 3 != 2) {  // every third image stays pending (compared by brute force) until the next train
      mih->train();
      fixed->train();
    }
    substrings.insert(mih->stats()["substrings"].get<std::uint64_t>());
    const Planted p = planted(db, 20, 10, rng);
    check_equal(*bf, *mih, p.query, {24}, 1, bf->images().size() / 2 + 1);
    check_equal(*bf, *fixed, p.query, {24});
  }
  for (auto* index : {mih.get(), fixed.get()}) {
    index->train();
    const nlohmann::json stats = index->stats();
    CHECK(stats["picked_for_rows"].get<std::uint64_t>() * 2 > index->descriptors());
    CHECK(stats["bit_order"] == "learned");
    const std::string path = dir.file("index.mih");
    search::save_index(*index, index->layout(), 0.0, path);
    const search::LoadedIndex loaded = search::load_index(path);
    CHECK(loaded.index->spec() == index->spec());
    const nlohmann::json again = loaded.index->stats();
    for (const char* key : {"substrings", "widths", "bit_order", "picked_for_rows", "rows"})
      CHECK(again[key] == stats[key]);
    CHECK(again["rows_in_tables"] == index->descriptors());
    const Planted p = planted(db, 40, 10, rng);
    check_equal(*bf, *loaded.index, p.query, {0, 24, 60});
  }
  // Built by adds (its vectors grown by doubling) or loaded at once, the same index counts the same
  // bytes: what it holds, not the capacity it never wrote.
  auto grown = search::create_index("mih:substrings=12", db.header);
  for (const ImageRecord& image : db.images) grown->add(image);
  grown->train();
  REQUIRE(grown->stats()["rows_in_tables"] == grown->descriptors());
  const std::string path = dir.file("grown.mih");
  search::save_index(*grown, grown->layout(), 0.0, path);
  CHECK(search::load_index(path).index->memory_bytes() == grown->memory_bytes());
}

TEST_CASE("mih: the learned bit order spreads correlated bits over the substrings", "[mih]") {
  // Bits in identical pairs (2k, 2k + 1): runs of consecutive bits would give every 16-bit substring
  // 8 bits of entropy (a row's bucket ~ 4000 / 256 = 16 rows); the learned order puts the two bits of
  // a pair into different substrings (16 independent bits: ~1 row).
  const Header h = plain_header();
  std::mt19937_64 rng(5);
  DescriptorSet db;
  db.header = h;
  for (std::uint64_t img = 0; img < 8; ++img) {
    BitMatrix d(256, 500);
    for (std::size_t r = 0; r < d.rows(); ++r)
      for (std::size_t k = 0; k < 128; ++k) {
        const bool b = (rng() & 1U) != 0;
        d.set(r, 2 * k, b);
        d.set(r, 2 * k + 1, b);
      }
    db.images.push_back(record(h, img, d));
  }
  const auto bf = build("bf", db);
  const auto mih = build("mih:substrings=16", db);
  const nlohmann::json stats = mih->stats();
  REQUIRE(stats["bit_order"] == "learned");
  for (const auto& mean : stats["mean_bucket_of_a_row"]) CHECK(mean.get<double>() < 3.0);
  const Planted p = planted(db, 30, 8, rng);
  CHECK(check_equal(*bf, *mih, p.query, {0, 16, 40}) > 0);
}

TEST_CASE("mih: truncated, corrupted and structurally wrong payloads fail cleanly", "[mih]") {
  test::TempDir dir;
  const auto db = test::random_set({70, 0, 0, 0, 0, 2, 5, 4});  // a small payload: every byte is tried
  const auto index = build("mih:substrings=3", db);
  const std::string path = dir.file("index.mih");
  search::save_index(*index, index->layout(), 0.0, path);
  const std::string file = test::read_file(path);
  check_damage(file, dir.file("bad"), db, 7, "mih");
  // Structural rules, with a valid checksum: each edit of the payload's fixed fields is refused.
  const FileParts parts = split_file(file);
  const auto edited = [&](std::size_t at, std::uint32_t value) {
    std::string p = parts.payload;
    std::memcpy(p.data() + at, &value, 4);
    test::write_file(dir.file("edited"), with_payload(parts.before, p));
    return dir.file("edited");
  };
  CHECK_THROWS_AS(search::load_index(edited(0, 3)), FormatError);   // row words
  CHECK_THROWS_AS(search::load_index(edited(4, 4)), FormatError);   // M differs from substrings=3
  CHECK_THROWS_AS(search::load_index(edited(8, 65)), FormatError);  // a substring wider than 64 bits
  CHECK_THROWS_AS(search::load_index(edited(8, 25)), FormatError);  // widths no longer sum to 70
  CHECK_NOTHROW(search::load_index(edited(8, 24)));                 // the same widths: still valid
}

TEST_CASE("mih: equals bf on real ORB descriptors (Corridor, UKBench)", "[mih][real]") {
  // Query first, then the database: a corridor query image and 15 reference images (its place among
  // them), a UKBench image and the next 7 (the same object in 3 of them).
  std::vector<std::string> corridor_names{"query/0000005.jpg"}, ukbench_names;
  for (int i = 0; i < 15; ++i)
    corridor_names.push_back("ref/" + std::string(7 - std::to_string(i).size(), '0') + std::to_string(i) + ".jpg");
  for (int i = 0; i < 8; ++i) ukbench_names.push_back("images/ukbench0000" + std::to_string(i) + ".jpg");
  const std::vector<ImageRecord> corridor = test::orb_records("corridor", corridor_names);
  const std::vector<ImageRecord> ukbench = test::orb_records("ukbench_first56", ukbench_names);
  for (const auto* images : {&corridor, &ukbench}) {
    DescriptorSet db;
    db.header = test::orb_header();
    db.images.assign(images->begin() + 1, images->end());
    REQUIRE(!db.images.empty());
    const auto bf = build("bf", db);
    const auto mih = build("mih", db);
    CHECK(mih->stats()["bit_order"] == "learned");  // the permuted layout
    CHECK(check_equal(*bf, *mih, images->front(), {0, 10, 24, 50}) > 0);
  }
}

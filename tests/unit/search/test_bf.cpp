// Brute force is exact: its scores equal a naive double loop (mutual nearest neighbours with ties to
// the lowest index, as OpenCV's BFMatcher crossCheck), for every width and every kernel this CPU runs,
// with weighted cues, threads and the incremental limit.
#include <catch2/catch.hpp>

#include <opencv2/features2d.hpp>

#include <map>
#include <random>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/registry.hpp>

#include "testdata.hpp"

using namespace vpr;
using vpr::search::Hit;

namespace {

// The expected hits: per image, count of query descriptors i whose nearest j (lowest on ties) has i as
// its nearest (lowest on ties) and distance <= t (mutual), or just distance <= t (nearest).
std::vector<Hit> expected(const DescriptorSet& db, const ImageRecord& q, std::uint32_t t, bool mutual,
                          std::size_t limit) {
  std::vector<Hit> hits;
  const std::size_t nq = q.size();
  for (std::size_t p = 0; p < std::min(limit, db.images.size()); ++p) {
    const ImageRecord& r = db.images[p];
    const std::size_t nr = r.size();
    if (nq == 0 || nr == 0) continue;
    std::vector<std::uint32_t> qb(nq, UINT32_MAX), qa(nq), rb(nr, UINT32_MAX), ra(nr);
    for (std::size_t i = 0; i < nq; ++i)
      for (std::size_t j = 0; j < nr; ++j) {
        const std::uint32_t d = test::naive_search_distance(db.header, q, i, r, j);
        if (d < qb[i]) qb[i] = d, qa[i] = static_cast<std::uint32_t>(j);
        if (d < rb[j]) rb[j] = d, ra[j] = static_cast<std::uint32_t>(i);
      }
    std::uint32_t count = 0;
    for (std::size_t i = 0; i < nq; ++i)
      if (qb[i] <= t && (!mutual || ra[qa[i]] == i)) ++count;
    if (count > 0)
      hits.push_back({static_cast<std::uint32_t>(p), static_cast<double>(count) / static_cast<double>(nq), count});
  }
  return hits;
}

std::vector<Hit> run(const search::Index& index, const ImageRecord& q, std::uint32_t t, const std::string& score,
                     unsigned threads, std::size_t limit = SIZE_MAX) {
  search::QueryOptions o;
  o.threshold = t;
  o.score = score;
  o.threads = threads;
  o.limit = limit;
  auto hits = index.query(q, o);
  search::rank_hits(hits, 0);
  return hits;
}

// Queries made of noisy copies of database descriptors (planted neighbours) and random ones.
ImageRecord planted_query(const DescriptorSet& db, std::size_t n, std::uint32_t flips, std::mt19937_64& rng) {
  ImageRecord q = ImageRecord::empty_for(db.header);
  q.name = "query";
  q.width = 640;
  q.height = 480;
  q.descriptors.resize(n);
  if (db.header.cue_bits > 0) q.cue_bits.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    q.keypoints.push_back({});
    const ImageRecord& src = db.images[rng() % db.images.size()];
    if (i % 3 != 2 && src.size() > 0) {
      const std::size_t k = rng() % src.size();
      std::copy_n(src.descriptors.row(k), src.descriptors.stride_words(), q.descriptors.row(i));
      for (std::uint32_t f = 0; f < flips; ++f) {
        const std::size_t bit = rng() % db.header.descriptor_bits;
        q.descriptors.set(i, bit, !q.descriptors.get(i, bit));
      }
      if (db.header.cue_bits > 0) std::copy_n(src.cue_bits.row(k), src.cue_bits.stride_words(), q.cue_bits.row(i));
    } else {
      test::randomize_row(q.descriptors, i, rng);
      if (db.header.cue_bits > 0) test::randomize_row(q.cue_bits, i, rng);
    }
  }
  return q;
}

void sort_hits(std::vector<Hit>& h) { search::rank_hits(h, 0); }

}  // namespace

TEST_CASE("bf: scores equal a naive double loop for every width and kernel", "[bf]") {
  const std::string before = hamming::active().name;
  for (const hamming::Kernel* k : hamming::compiled()) {
    if (!hamming::supported(*k)) continue;
    hamming::select(k->name);
    for (std::uint32_t bits : {8U, 64U, 100U, 128U, 256U, 257U, 486U, 512U, 1024U}) {
      INFO("kernel " << k->name << " bits " << bits);
      const auto db = test::random_set({bits, 0, 0, 0, 0, 7, 40, bits});
      auto index = search::create_index("bf", db.header);
      for (const auto& r : db.images) index->add(r);
      std::mt19937_64 rng(bits);
      for (int trial = 0; trial < 3; ++trial) {
        const ImageRecord q = planted_query(db, 37, bits / 20, rng);
        const std::uint32_t t = search::threshold_from_ratio(0.1, bits) + static_cast<std::uint32_t>(trial) * bits / 8;
        for (const char* score : {"mutual", "nearest"}) {
          auto want = expected(db, q, t, std::string(score) == "mutual", SIZE_MAX);
          sort_hits(want);
          CHECK(run(*index, q, t, score, 1) == want);
        }
      }
    }
  }
  hamming::select(before);
}

TEST_CASE("bf: ties resolve as OpenCV's BFMatcher with crossCheck", "[bf]") {
  // 8-bit descriptors of 5 random bits: many equal distances.
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    DescriptorSet db = test::random_set({8, 0, 0, 0, 0, 1, 40, static_cast<std::uint64_t>(trial)});
    auto index = search::create_index("bf", db.header);
    index->add(db.images[0]);
    const ImageRecord q = planted_query(db, 30, 1, rng);
    cv::Mat qm(static_cast<int>(q.size()), 1, CV_8U), tm(static_cast<int>(db.images[0].size()), 1, CV_8U);
    for (int i = 0; i < qm.rows; ++i)
      qm.at<std::uint8_t>(i) = static_cast<std::uint8_t>(q.descriptors.row(static_cast<std::size_t>(i))[0]);
    for (int j = 0; j < tm.rows; ++j)
      tm.at<std::uint8_t>(j) = static_cast<std::uint8_t>(db.images[0].descriptors.row(static_cast<std::size_t>(j))[0]);
    cv::BFMatcher matcher(cv::NORM_HAMMING, true);
    std::vector<cv::DMatch> matches;
    matcher.match(qm, tm, matches);
    for (std::uint32_t t = 0; t <= 8; ++t) {
      std::uint32_t cv_count = 0;
      for (const auto& m : matches)
        if (m.distance <= static_cast<float>(t)) ++cv_count;
      const auto hits = run(*index, q, t, "mutual", 1);
      CHECK((hits.empty() ? 0U : hits[0].matches) == cv_count);
    }
  }
}

TEST_CASE("bf: weighted cues give d + W * d_cue, the same as appending W copies", "[bf]") {
  const auto weighted = test::random_set({128, 0, 0, 10, 0, 6, 30, 11});  // label cue of 10 bits, weight 4, weighted
  // The same descriptors with the cue string appended 4 times instead.
  DescriptorSet appended = weighted;
  Header& h = appended.header;
  h.cues[0].mode = "append";
  h.cues[0].offset = 128;
  h.descriptor_bits = 128 + 4 * 10;
  h.cue_bits = 0;
  for (auto& r : appended.images) {
    BitMatrix d(h.descriptor_bits, r.size());
    for (std::size_t k = 0; k < r.size(); ++k) {
      for (std::uint32_t b = 0; b < 128; ++b) d.set(k, b, r.descriptors.get(k, b));
      for (std::uint32_t c = 0; c < 4; ++c)
        for (std::uint32_t b = 0; b < 10; ++b) d.set(k, 128 + c * 10 + b, r.cue_bits.get(k, b));
    }
    r.descriptors = std::move(d);
    r.cue_bits = BitMatrix(0);
  }
  REQUIRE(h.augmented_bits() == weighted.header.augmented_bits());
  auto wi = search::create_index("bf", weighted.header);
  auto ai = search::create_index("bf", appended.header);
  for (std::size_t p = 0; p < weighted.images.size(); ++p) {
    wi->add(weighted.images[p]);
    ai->add(appended.images[p]);
  }
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const ImageRecord qw = planted_query(weighted, 25, 6, rng);
    ImageRecord qa = qw;
    qa.descriptors = BitMatrix(h.descriptor_bits, qw.size());
    for (std::size_t k = 0; k < qw.size(); ++k) {
      for (std::uint32_t b = 0; b < 128; ++b) qa.descriptors.set(k, b, qw.descriptors.get(k, b));
      for (std::uint32_t c = 0; c < 4; ++c)
        for (std::uint32_t b = 0; b < 10; ++b) qa.descriptors.set(k, 128 + c * 10 + b, qw.cue_bits.get(k, b));
    }
    qa.cue_bits = BitMatrix(0);
    for (std::uint32_t t : {10U, 16U, 30U, 60U}) {
      auto want = expected(weighted, qw, t, true, SIZE_MAX);
      sort_hits(want);
      CHECK(run(*wi, qw, t, "", 1) == want);
      CHECK(run(*ai, qa, t, "", 1) == want);
    }
  }
}

TEST_CASE("bf: threads and the image limit do not change the answer", "[bf]") {
  const auto db = test::random_set({256, 0, 0, 0, 0, 23, 60, 5});
  auto index = search::create_index("bf", db.header);
  for (const auto& r : db.images) index->add(r);
  std::mt19937_64 rng(9);
  const ImageRecord q = planted_query(db, 50, 10, rng);
  const auto one = run(*index, q, 30, "", 1);
  REQUIRE(!one.empty());
  for (unsigned threads : {2U, 3U, 8U, 64U}) CHECK(run(*index, q, 30, "", threads) == one);
  for (std::size_t limit : {std::size_t{0}, std::size_t{1}, std::size_t{10}, std::size_t{23}}) {
    auto want = expected(db, q, 30, true, limit);
    sort_hits(want);
    CHECK(run(*index, q, 30, "", 2, limit) == want);
  }
  // An empty query or a database image without descriptors scores nothing.
  ImageRecord empty = ImageRecord::empty_for(db.header);
  CHECK(run(*index, empty, 30, "", 1).empty());
  CHECK_THROWS_AS(run(*index, q, 30, "votes", 1), UsageError);
}

// Helpers shared by the tests of the search methods (test_hbst, test_lsh, test_bow): headers and
// records built by hand, and access to an index file's payload for crafted corruptions.
#pragma once

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include "testdata.hpp"

namespace vpr::searchtest {

using search::Hit;

inline Header plain_header(std::uint32_t bits = 256) {
  Header h;
  h.descriptor = "test";
  h.descriptor_bits = bits;
  h.base_bits = bits;
  return h;
}

// A header with one weighted-mode cue "kc" of `bits` bits and weight `weight` (formats/cues.md).
inline Header weighted_header(std::uint32_t bits, std::uint32_t weight) {
  Header h = plain_header();
  h.cues.push_back({"kc",
                    "kc:9x9,weight=" + std::to_string(weight) + ",mode=weighted",
                    bits,
                    weight,
                    "weighted",
                    0,
                    {{"u", 9}, {"v", 9}}});
  h.cue_bits = bits;
  return h;
}

inline ImageRecord record(const Header& h, std::uint64_t id, const BitMatrix& descriptors,
                          const BitMatrix* cues = nullptr) {
  ImageRecord r = ImageRecord::empty_for(h);
  r.id = id;
  r.name = "images/img" + std::to_string(id) + ".png";
  r.width = 640;
  r.height = 480;
  r.descriptors = descriptors;
  r.keypoints.resize(descriptors.rows());
  if (cues != nullptr) r.cue_bits = *cues;
  validate(r, h, "test record");
  return r;
}

// A matrix of `rows` strings with the given set bits.
inline BitMatrix rows_with_bits(std::uint32_t width, const std::vector<std::vector<std::uint32_t>>& bits) {
  BitMatrix m(width, bits.size());
  for (std::size_t r = 0; r < bits.size(); ++r)
    for (std::uint32_t b : bits[r]) m.set(r, b, true);
  return m;
}

// One descriptor (row r of image `image`) as a query record of its own.
inline ImageRecord single(const Header& h, const ImageRecord& src, std::size_t r) {
  BitMatrix d(h.descriptor_bits, 1);
  std::copy_n(src.descriptors.row(r), d.stride_words(), d.row(0));
  if (h.cue_bits == 0) return record(h, 1000000, d);
  BitMatrix c(h.cue_bits, 1);
  std::copy_n(src.cue_bits.row(r), c.stride_words(), c.row(0));
  return record(h, 1000000, d, &c);
}

inline std::uint32_t matches_of(const std::vector<Hit>& hits, std::uint32_t image) {
  for (const Hit& h : hits)
    if (h.image == image) return h.matches;
  return 0;
}

struct FileParts {
  std::string before;   // everything before the payload
  std::string payload;  // the payload bytes
};

inline FileParts split_file(const std::string& file) {
  REQUIRE(file.size() >= 16);
  std::uint64_t length = 0;
  std::memcpy(&length, file.data() + file.size() - 12, 8);
  REQUIRE(length + 16 <= file.size());
  const std::size_t start = file.size() - 16 - static_cast<std::size_t>(length);
  return {file.substr(0, start), file.substr(start, static_cast<std::size_t>(length))};
}

// A file with `payload` in place of the stored one, with a correct trailer (length and CRC).
inline std::string with_payload(const std::string& before, const std::string& payload) {
  std::string out = before + payload;
  const std::uint64_t length = payload.size();
  const std::uint32_t crc = io::crc32_update(0, out.data(), out.size());
  out += "END!";
  out.append(reinterpret_cast<const char*>(&length), 8);
  out.append(reinterpret_cast<const char*>(&crc), 4);
  return out;
}

inline std::unique_ptr<search::Index> build(const std::string& spec, const DescriptorSet& db) {
  auto index = search::create_index(spec, db.header);
  for (const ImageRecord& r : db.images) index->add(r);
  index->train();
  return index;
}

// The hits of a query, ranked (score, threads and limit as QueryOptions has them).
inline std::vector<Hit> ranked(const search::Index& index, const ImageRecord& q, std::uint32_t threshold,
                               const std::string& score, unsigned threads = 1, std::size_t limit = SIZE_MAX) {
  search::QueryOptions o;
  o.threshold = threshold;
  o.score = score;
  o.threads = threads;
  o.limit = limit;
  auto hits = index.query(q, o);
  search::rank_hits(hits, 0);
  return hits;
}

inline std::vector<Hit> run(const search::Index& index, const ImageRecord& q, std::uint32_t threshold,
                            std::size_t limit = SIZE_MAX) {
  return ranked(index, q, threshold, "", 1, limit);
}

inline void flip(BitMatrix& m, std::size_t r, std::size_t bit) { m.set(r, bit, !m.get(r, bit)); }

// Queries made of exact copies (i % 4 == 0), noisy copies and random descriptors.
// A query of noisy copies of database descriptors: every 4th an exact copy, every 4th (from the
// fourth) a random string, the others with up to max_flips bits flipped.
struct Planted {
  ImageRecord query;
  std::vector<int> source;  // per query descriptor: source image, or -1
  std::vector<int> flips;   // bits flipped in the copy
};

inline Planted planted(const DescriptorSet& db, std::size_t n, std::uint32_t max_flips, std::mt19937_64& rng) {
  const Header& h = db.header;
  Planted p;
  p.query = ImageRecord::empty_for(h);
  p.query.name = "query";
  p.query.descriptors.resize(n);
  if (h.cue_bits > 0) p.query.cue_bits.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    p.query.keypoints.push_back({});
    const std::size_t s = rng() % db.images.size();
    const ImageRecord& src = db.images[s];
    if (i % 4 != 3 && src.size() > 0) {
      const std::size_t r = rng() % src.size();
      std::copy_n(src.descriptors.row(r), src.descriptors.stride_words(), p.query.descriptors.row(i));
      if (h.cue_bits > 0) std::copy_n(src.cue_bits.row(r), src.cue_bits.stride_words(), p.query.cue_bits.row(i));
      const int f = (i % 4 == 0 || max_flips == 0) ? 0 : static_cast<int>(rng() % (max_flips + 1));
      for (int k = 0; k < f; ++k) flip(p.query.descriptors, i, rng() % h.descriptor_bits);
      p.source.push_back(static_cast<int>(s));
      p.flips.push_back(f);
    } else {
      test::randomize_row(p.query.descriptors, i, rng);
      if (h.cue_bits > 0) test::randomize_row(p.query.cue_bits, i, rng);
      p.source.push_back(-1);
      p.flips.push_back(0);
    }
  }
  return p;
}

// Every reported vote is real (per query descriptor, per image), the per-descriptor answers add up to
// the whole query's, and exact copies are always found.
inline void check_votes_are_real(const search::Index& index, const DescriptorSet& db, const Planted& p,
                                 std::uint32_t threshold) {
  const Header& h = db.header;
  const std::size_t nq = p.query.size();
  std::map<std::uint32_t, std::uint32_t> counts;
  for (std::size_t i = 0; i < nq; ++i) {
    const auto hits = run(index, single(h, p.query, i), threshold);
    for (const Hit& hit : hits) {
      REQUIRE(hit.image < db.images.size());
      REQUIRE(hit.matches == 1);
      const ImageRecord& r = db.images[hit.image];
      bool real = false;
      for (std::size_t j = 0; j < r.size() && !real; ++j)
        real = test::naive_search_distance(h, p.query, i, r, j) <= threshold;
      REQUIRE(real);
      ++counts[hit.image];
    }
    if (p.source[i] >= 0 && p.flips[i] == 0) REQUIRE(matches_of(hits, static_cast<std::uint32_t>(p.source[i])) == 1);
  }
  const auto hits = run(index, p.query, threshold);
  REQUIRE(hits.size() == counts.size());
  for (const Hit& hit : hits) {
    REQUIRE(counts[hit.image] == hit.matches);
    REQUIRE(hit.score == Approx(static_cast<double>(hit.matches) / static_cast<double>(nq)));
  }
}

// The damage every index file must survive (file: a saved index of `db`; scratch: a path to write
// to): cut anywhere (every 97th prefix, then every one from 40 bytes before the payload), and every
// `flip_stride`-th payload byte flipped, all rejected; then each payload bit flipped with a recomputed
// checksum, so that only the payload's own rules can catch it: rejected, or loaded into an index that
// answers with real images and counts only. Prints and returns the number of those flips rejected.
inline std::size_t check_damage(const std::string& file, const std::string& scratch, const DescriptorSet& db,
                                std::size_t flip_stride, const std::string& label) {
  const FileParts parts = split_file(file);
  for (std::size_t n = 0; n < file.size(); n += (n + 40 >= parts.before.size() ? 1U : 97U)) {
    test::write_file(scratch, file.substr(0, n));
    INFO("cut at " << n << " of " << file.size());
    CHECK_THROWS_AS(search::load_index(scratch), FormatError);  // TruncatedError is a FormatError
  }
  test::write_file(scratch, file.substr(0, parts.before.size() + parts.payload.size() / 2));
  CHECK_THROWS_AS(search::load_index(scratch), TruncatedError);

  for (std::size_t i = 0; i < parts.payload.size(); i += flip_stride) {
    std::string bad = file;
    bad[parts.before.size() + i] = static_cast<char>(bad[parts.before.size() + i] ^ 0x5A);
    test::write_file(scratch, bad);
    INFO("flipped payload byte " << i);
    CHECK_THROWS_AS(search::load_index(scratch), FormatError);
  }
  std::size_t caught = 0, loaded = 0;
  for (std::size_t i = 0; i < parts.payload.size(); ++i) {
    std::string p = parts.payload;
    p[i] = static_cast<char>(p[i] ^ (1 << (i % 8)));
    test::write_file(scratch, with_payload(parts.before, p));
    try {
      auto l = search::load_index(scratch);
      ++loaded;
      for (std::uint32_t img = 0; img < db.images.size(); ++img)
        for (const Hit& hit : run(*l.index, db.images[img], 40)) {
          REQUIRE(hit.image < db.images.size());
          REQUIRE(hit.matches <= db.images[img].size());
        }
    } catch (const FormatError&) {
      ++caught;
    }
  }
  std::cout << label << " payload bit flips with a valid checksum: " << caught << " rejected, " << loaded
            << " loaded\n";
  return caught;
}

}  // namespace vpr::searchtest

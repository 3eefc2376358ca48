// scale_data: the database and queries of the scale test (tests/bench/scale.sh, docs/performance.md
// "Scale"), written as descriptor streams (formats/descriptor-set.md) so that the real tools index and
// query them.
//
//   scale_data IMAGES PER_IMAGE QUERIES DB_OUT QUERIES_OUT [SEED]
//   scale_data --real IMAGES PER_IMAGE QUERIES DB_OUT QUERIES_OUT [SEED]
//
// --real (docs/scale.md): real-derived descriptors instead, the frames of bench_data.hpp's ScaleData
// (jittered copies of the real ORB descriptors of the repository's images); query q ("q/NNNN") is
// frame q * IMAGES / QUERIES made again with other jitter (another frame of the same place).
//
// The database: IMAGES images "db/NNNNNNN" of PER_IMAGE uniformly random 256-bit descriptors each
// (an "orb" layout; random strings are ~128 bits apart, so a match at the paper's threshold of 25
// bits is never chance). Query q ("q/NNNN") is a planted near-duplicate of database image
// planted(q) = (q * IMAGES) / QUERIES + q % 7: every descriptor of that image with 1..8 random bits
// flipped (below the threshold), in shuffled order. The answer of query q is therefore that image,
// with every one of its descriptors matched; scale.sh checks it against the rankings.
// Generated image by image, so memory stays at one image whatever IMAGES is.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "bench_data.hpp"

namespace {

vpr::ImageRecord random_image(const vpr::Header& header, const std::string& name, std::uint64_t id,
                              std::size_t descriptors, std::mt19937_64& rng) {
  vpr::ImageRecord r = vpr::ImageRecord::empty_for(header);
  r.id = id;
  r.name = name;
  r.width = 1000;
  r.height = 1000;
  r.keypoints.resize(descriptors);
  r.descriptors.resize(descriptors);
  for (std::size_t k = 0; k < descriptors; ++k) {
    r.keypoints[k] = {static_cast<float>(k % 1000), static_cast<float>(k / 1000), 31.0F, -1.0F, 1.0F, 0};
    for (std::size_t w = 0; w < r.descriptors.stride_words(); ++w) r.descriptors.row(k)[w] = rng();
  }
  return r;
}

// The planted query: a copy of `image` with 1..8 bits flipped per descriptor, rows shuffled.
vpr::ImageRecord planted_query(const vpr::ImageRecord& image, const std::string& name, std::uint64_t id,
                               std::mt19937_64& rng) {
  vpr::ImageRecord q = image;
  q.id = id;
  q.name = name;
  std::vector<std::size_t> order(image.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::shuffle(order.begin(), order.end(), rng);
  for (std::size_t k = 0; k < order.size(); ++k) {
    std::copy_n(image.descriptors.row(order[k]), q.descriptors.stride_words(), q.descriptors.row(k));
    q.keypoints[k] = image.keypoints[order[k]];
    const int flips = 1 + static_cast<int>(rng() % 8);
    for (int f = 0; f < flips; ++f) {
      const std::size_t bit = rng() % 256;
      q.descriptors.set(k, bit, !q.descriptors.get(k, bit));
    }
  }
  return q;
}

}  // namespace

// --real: the database and the queries from real-derived frames.
void write_real(std::size_t images, std::size_t per, std::size_t queries, const char* db_out, const char* q_out,
                std::uint64_t seed) {
  const vpr::bench::ScaleData data = vpr::bench::scale_data(images, per, seed);
  auto db = vpr::io::open_writer(db_out, vpr::io::Encoding::stream, data.header);
  vpr::bench::for_each_frame(data, [&](vpr::ImageRecord&& frame, std::size_t) {
    db->write(frame);
    return true;
  });
  db->finish();
  auto qs = vpr::io::open_writer(q_out, vpr::io::Encoding::stream, data.header);
  std::size_t next = 0;
  char name[32];
  vpr::bench::for_each_frame(
      data,
      [&](vpr::ImageRecord&& frame, std::size_t) {
        if (frame.id == next * images / queries) {
          std::snprintf(name, sizeof name, "q/%04zu", next);
          frame.name = name;
          frame.id = next;
          qs->write(frame);
          ++next;
        }
        return next < queries;
      },
      seed + 1);
  qs->finish();
}

int main(int argc, char** argv) {
  const bool real = argc > 1 && std::string(argv[1]) == "--real";
  if (real) {
    --argc;
    ++argv;
  }
  if (argc < 6 || argc > 7) {
    std::fprintf(stderr, "usage: scale_data [--real] IMAGES PER_IMAGE QUERIES DB_OUT QUERIES_OUT [SEED]\n");
    return 2;
  }
  try {
    const std::size_t images = std::stoull(argv[1]), per = std::stoull(argv[2]), queries = std::stoull(argv[3]);
    const std::uint64_t seed = argc == 7 ? std::stoull(argv[6]) : 1;
    if (queries == 0 || images < 7 * queries) throw vpr::UsageError("need QUERIES > 0 and IMAGES >= 7 * QUERIES");
    if (real) {
      write_real(images, per, queries, argv[4], argv[5], seed);
      return 0;
    }
    vpr::Header header;
    header.descriptor = "orb";
    header.descriptor_bits = 256;
    header.base_bits = 256;
    auto db = vpr::io::open_writer(argv[4], vpr::io::Encoding::stream, header);
    auto qs = vpr::io::open_writer(argv[5], vpr::io::Encoding::stream, header);
    std::mt19937_64 rng(seed), qrng(seed ^ 0x5eedULL);
    std::size_t next_query = 0;
    char name[32];
    for (std::size_t i = 0; i < images; ++i) {
      std::snprintf(name, sizeof name, "db/%07zu", i);
      const vpr::ImageRecord image = random_image(header, name, i, per, rng);
      db->write(image);
      // Queries are planted in database order, so they are written as their images go by.
      while (next_query < queries && (next_query * images) / queries + next_query % 7 == i) {
        std::snprintf(name, sizeof name, "q/%04zu", next_query);
        qs->write(planted_query(image, name, next_query, qrng));
        ++next_query;
      }
    }
    db->finish();
    qs->finish();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "scale_data: error: %s\n", e.what());
    return 1;
  }
}

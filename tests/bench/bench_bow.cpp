// bench_bow: bag of binary words (lib/vpr/search/bow) at the paper's KITTI scale (REFERENCE.md sec.
// 4-5) on the 454 x 1000 real-ORB sequence of bench_data.hpp:
//   - vocabulary training (k=10, L=6) on all descriptors with 1 and 2 threads (the trees must be
//     identical), saving and loading it, and loading a synthetic full k=10, L=6 vocabulary (1M words);
//   - the incremental protocol (per frame: query against every earlier frame, add, train) with the
//     pre-trained vocabulary (vocabulary=FILE; train() is then a no-op), ms per frame for the score
//     `vocabulary` (l1) and `associations`; and with the vocabulary trained by the index itself
//     (the doubling rule of bow.cpp);
//   - quality: the share of frames with an earlier frame copied from the same real image (an "easy"
//     pair, bench_data.hpp `source`) whose best hit is such a frame.
// Against DBoW2 measured on this machine kind: 3.4 ms per frame, 43 s training. Targets: <= 1.5 ms
// per frame, training <= 10 s on two threads.
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/hamming.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"

namespace {

constexpr double kPeerMsPerFrame = 3.4;  // DBoW2 k10 L6 (REFERENCE.md sec. 5)
constexpr double kPeerTrainS = 43.0;
constexpr double kTargetMs = 1.5;
constexpr double kTargetTrainS = 10.0;

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

struct Result {
  double query_ms = 0, add_ms = 0, train_ms = 0;
  std::size_t easy = 0, found = 0;
  std::string stats;
};

Result run(const vpr::bench::Sequence& seq, const std::string& spec, const std::string& score,
           std::uint32_t threshold) {
  auto index = vpr::search::create_index(spec, seq.header);
  vpr::search::QueryOptions o;
  o.score = score;
  o.threshold = threshold;
  Result r;
  vpr::bench::StepTimes times;
  for (std::size_t f = 0; f < seq.images.size(); ++f) {
    std::vector<vpr::search::Hit> hits = vpr::bench::incremental_step(*index, seq.images[f], o, times);
    bool has_easy = false;
    for (std::size_t p = 0; p < f; ++p) has_easy = has_easy || seq.source[p] == seq.source[f];
    if (!has_easy) continue;
    ++r.easy;
    vpr::search::rank_hits(hits, 1);
    if (!hits.empty() && seq.source[hits.front().image] == seq.source[f]) ++r.found;
  }
  const double n = static_cast<double>(seq.images.size());
  r.query_ms = 1e3 * times.query / n;
  r.add_ms = 1e3 * times.add / n;
  r.train_ms = 1e3 * times.train / n;
  r.stats = index->stats().dump();
  return r;
}

// A full k = 10, L = 6 tree (1111111 nodes, 10^6 words) with random descriptors, written by the
// rules of formats/vocabulary.md sec. 2.
void write_full_vocabulary(const std::string& path, const std::string& layout) {
  std::vector<std::uint32_t> parent{0xFFFFFFFFU}, count;
  std::size_t level_begin = 0, level_end = 1;
  for (int d = 0; d < 6; ++d) {
    for (std::size_t p = level_begin; p < level_end; ++p)
      for (int c = 0; c < 10; ++c) parent.push_back(static_cast<std::uint32_t>(p));
    level_begin = level_end;
    level_end = parent.size();
  }
  const std::size_t m = parent.size();
  count.assign(m, 0);
  for (std::size_t i = 1; i < m; ++i) ++count[parent[i]];
  std::vector<double> weight(m, 0.0);
  std::vector<std::uint64_t> desc(m * 4, 0);
  std::mt19937_64 rng(3);
  for (std::size_t i = 4; i < desc.size(); ++i) desc[i] = rng();
  for (std::size_t i = 0; i < m; ++i)
    if (count[i] == 0) weight[i] = 1.0 + static_cast<double>(i % 7);
  vpr::io::ByteSink sink(path);
  std::uint32_t crc = 0;
  const auto put = [&](const void* p, std::size_t n) {
    sink.write(p, n);
    crc = vpr::io::crc32_update(crc, p, n);
  };
  const unsigned char magic[8] = {0x89, 'V', 'P', 'R', 'V', 'O', 'C', '\n'};
  put(magic, 8);
  const std::uint16_t ver[2] = {1, 0};
  put(ver, 4);
  const std::uint32_t kl[2] = {10, 6};
  put(kl, 8);
  const std::uint8_t ws[4] = {0, 0, 0, 0};
  put(ws, 4);
  const std::uint32_t rw = 4, len = static_cast<std::uint32_t>(layout.size());
  put(&rw, 4);
  put(&len, 4);
  put(layout.data(), layout.size());
  const std::uint64_t mm = m;
  put(&mm, 8);
  put(parent.data(), m * 4);
  put(count.data(), m * 4);
  put(weight.data(), m * 8);
  put(desc.data(), desc.size() * 8);
  sink.write(&crc, 4);
  sink.commit();
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t frames = 454;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) {
      frames = static_cast<std::size_t>(std::max(10L, std::atol(argv[++i])));
    } else {
      std::fprintf(stderr, "usage: bench_bow [--frames F]\n");
      return 2;
    }
  }
  const vpr::bench::Sequence seq = vpr::bench::kitti_scale_sequence(frames, 1000, 1);
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, seq.header.augmented_bits());
  const vpr::search::Metric metric(seq.header);
  const std::string layout = seq.header.layout_string();
  std::printf("bench_bow: %zu frames x 1000 %s-%u descriptors, kernel %s, association threshold %u\n\n",
              seq.images.size(), seq.header.descriptor.c_str(), seq.header.descriptor_bits, vpr::hamming::active().name,
              threshold);

  // Vocabulary training on every descriptor.
  vpr::BitMatrix rows(metric.row_words() * 64);
  std::vector<std::uint64_t> offsets{0};
  for (const auto& im : seq.images) {
    metric.append(im, rows);
    offsets.push_back(rows.rows());
  }
  vpr::search::bow::Vocabulary voc[2];
  double train_s[2] = {0, 0};
  for (unsigned t = 1; t <= 2; ++t) {
    vpr::search::bow::TrainOptions o;
    o.threads = t;
    const double t0 = now();
    voc[t - 1] = vpr::search::bow::Vocabulary::train(metric, layout, rows.data(), rows.rows(), offsets, o);
    train_s[t - 1] = now() - t0;
    std::printf("training k=10 L=6 on %zu descriptors, %u thread%s: %.2f s (%zu nodes, %zu words)\n", rows.rows(), t,
                t == 1 ? "" : "s", train_s[t - 1], voc[t - 1].nodes(), voc[t - 1].words());
  }
  std::printf(
      "  identical trees for 1 and 2 threads: %s; vs DBoW2's %.0f s: %.1fx faster on 2 threads; target <= %.0f s: %s\n",
      voc[0] == voc[1] ? "yes" : "NO", kPeerTrainS, kPeerTrainS / train_s[1], kTargetTrainS,
      train_s[1] <= kTargetTrainS ? "met" : "NOT met");
  const std::string path = "/tmp/bench_bow." + std::to_string(::getpid()) + ".voc";
  voc[1].save(path);
  double t0 = now();
  const auto loaded = vpr::search::bow::Vocabulary::load(path, metric, layout);
  std::printf("  saved and loaded it (binary) in %.1f ms\n", 1e3 * (now() - t0));
  const std::string big = path + ".full";
  write_full_vocabulary(big, layout);
  t0 = now();
  const auto full = vpr::search::bow::Vocabulary::load(big, metric, layout);
  std::printf("loading a full k=10 L=6 vocabulary (%zu nodes, %zu words): %.1f ms\n\n", full.nodes(), full.words(),
              1e3 * (now() - t0));
  std::remove(big.c_str());

  std::printf("%-40s %-13s %9s %8s %8s %8s %12s\n", "spec", "score", "ms/frame", "query", "add", "train", "easy found");
  bool met = true;
  const std::string file_spec = "bow:vocabulary=" + path;
  for (const auto& [spec, score] : std::vector<std::pair<std::string, std::string>>{
           {file_spec, "vocabulary"}, {file_spec, "associations"}, {"bow", "vocabulary"}}) {
    const Result r = run(seq, spec, score, threshold);
    const double ms = r.query_ms + r.add_ms + r.train_ms;
    std::printf("%-40s %-13s %9.3f %8.3f %8.3f %8.3f %5zu of %zu (%.3f)\n",
                spec == file_spec ? "bow:vocabulary=<trained above>" : spec.c_str(), score.c_str(), ms, r.query_ms,
                r.add_ms, r.train_ms, r.found, r.easy,
                static_cast<double>(r.found) / static_cast<double>(std::max<std::size_t>(1, r.easy)));
    if (spec == file_spec && score == "vocabulary") {
      std::printf("  vs DBoW2's %.1f ms/frame: %.2fx faster; target <= %.1f ms: %s\n", kPeerMsPerFrame,
                  kPeerMsPerFrame / ms, kTargetMs, ms <= kTargetMs ? "met" : "NOT met");
      met = met && ms <= kTargetMs;
    }
    std::printf("  %s\n", r.stats.c_str());
  }
  std::remove(path.c_str());
  met = met && train_s[1] <= kTargetTrainS;
  std::printf("\ntarget %s\n", met ? "met" : "NOT met");
  return 0;
}

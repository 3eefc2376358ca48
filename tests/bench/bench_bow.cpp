// bench_bow: bag of binary words (lib/vpr/search/bow) at the paper's KITTI scale (Schlegel & Grisetti
// 2019, sec. IV-D) on the loop sequence of real warped images (loop_sequence.hpp: 454 frames of 640 x 480, 1000
// ORB keypoints each), all on one thread unless said:
//   - vocabulary training (k=10, L=6) on all descriptors: ours with 1 and 2 threads (the trees must be
//     identical), and the reference trainer (reference_vocabulary.hpp: DBoW2's algorithm as its paper
//     describes it, k-means to convergence), the quality yardstick measured in the same run;
//   - the paper's incremental protocol with minimum gap T = 24 (per frame: query against the frames at
//     least T earlier, add, train) with a pre-trained vocabulary (vocabulary=FILE; train() is then a
//     no-op): ms per frame, max F1 and recall at 100% precision over the loop pairs, for the reference
//     vocabulary (through the text import, as DBoW2's own would be loaded) and ours; and with the
//     vocabulary trained by the index itself (the doubling rule of bow.cpp; --inside SPEC, repeatable:
//     those specs instead of "bow", e.g. bow:min_train=0; --inside-only: nothing else);
//   - saving and loading the vocabulary, and loading a synthetic full k=10, L=6 vocabulary (1M words).
// DBoW2 itself is not built here: its figures (one run on another 454-frame loop sequence of
// real warped frames: 2.82 ms per frame, 27.5 s training, max F1 0.993 and recall at 100% precision
// 0.982 for our scoring on its vocabulary) are quoted, never measured. Targets: our vocabulary within
// 0.01 of the reference's max F1 and recall at 100% precision, trained in <= 6.5 s on one thread.
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <vpr/core/hamming.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>

#include "loop_sequence.hpp"
#include "reference_vocabulary.hpp"

namespace {

constexpr double kTargetTrainS = 6.5;  // a quarter of DBoW2's 27.5 s, one thread

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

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
  vpr::bench::LoopOptions lo;
  std::size_t min_gap = 24;
  bool reference = true, inside = true, inside_only = false;
  std::vector<std::string> inside_specs;  // --inside SPEC: the specs trained inside the protocol (default "bow")
  std::uint64_t seeds = 0;
  vpr::search::bow::TrainOptions base;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) {
      lo.frames = std::max<std::size_t>(30, vpr::bench::count_argument("bench_bow", argv[++i]));
    } else if (a == "--seed" && i + 1 < argc) {
      lo.seed = vpr::bench::count_argument("bench_bow", argv[++i]);
    } else if (a == "--vocabulary-seed" && i + 1 < argc) {
      base.seed = vpr::bench::count_argument("bench_bow", argv[++i]);
    } else if (a == "--iterations" && i + 1 < argc) {
      base.max_iterations = static_cast<std::uint32_t>(vpr::bench::count_argument("bench_bow", argv[++i]));
    } else if (a == "--levels" && i + 1 < argc) {
      base.levels = static_cast<std::uint32_t>(vpr::bench::count_argument("bench_bow", argv[++i]));
    } else if (a == "--min-split" && i + 1 < argc) {
      base.min_split = static_cast<std::uint32_t>(vpr::bench::count_argument("bench_bow", argv[++i]));
    } else if (a == "--seeds" && i + 1 < argc) {
      seeds = vpr::bench::count_argument("bench_bow", argv[++i]);
    } else if (a == "--no-reference") {
      reference = false;
    } else if (a == "--no-inside") {
      inside = false;
    } else if (a == "--inside" && i + 1 < argc) {
      inside_specs.push_back(argv[++i]);
    } else if (a == "--inside-only") {
      inside_only = true;
    } else {
      std::fprintf(stderr,
                   "usage: bench_bow [--frames F] [--seed S] [--vocabulary-seed S] [--iterations N] [--levels L] "
                   "[--min-split M] [--seeds N] [--no-reference] "
                   "[--no-inside] [--inside SPEC]... [--inside-only]\n");
      return 2;
    }
  }
  double t0 = now();
  const vpr::bench::LoopData data = vpr::bench::loop_scale_sequence(lo);
  const vpr::bench::Sequence& seq = data.sequence;
  const double make_s = now() - t0;
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, seq.header.augmented_bits());
  const vpr::search::Metric metric(seq.header);
  const std::string layout = seq.header.layout_string();
  vpr::BitMatrix rows(metric.row_words() * 64);
  std::vector<std::uint64_t> offsets{0};
  std::size_t fewest = 1U << 30;
  for (const auto& im : seq.images) {
    metric.append(im, rows);
    offsets.push_back(rows.rows());
    fewest = std::min(fewest, im.size());
  }
  std::printf(
      "bench_bow: loop sequence seed %llu, %zu frames of %dx%d, %zu %s-%u descriptors (%zu to 1000 per frame), made "
      "and described in %.1f s; kernel %s, association threshold %u, minimum gap %zu\n\n",
      static_cast<unsigned long long>(lo.seed), seq.images.size(), lo.width, lo.height, rows.rows(),
      seq.header.descriptor.c_str(), seq.header.descriptor_bits, fewest, make_s, vpr::hamming::active().name, threshold,
      min_gap);

  if (inside_specs.empty()) inside_specs.push_back("bow");
  struct Row {
    std::string label, spec, score;
    double train_s;
  };
  const auto print_header = [] {
    std::printf("%-40s %9s %8s %8s %8s %7s %9s %10s\n", "vocabulary (score)", "ms/frame", "query", "add", "train",
                "max F1", "R@100%P", "training");
  };
  // One row: the incremental protocol with the row's index and score.
  const auto run_row = [&](const Row& row) {
    auto index = vpr::search::create_index(row.spec, seq.header);
    vpr::search::QueryOptions o;
    o.score = row.score;
    o.threshold = threshold;
    const vpr::bench::IncrementalRun r = vpr::bench::run_incremental(*index, seq.images, o, min_gap);
    const vpr::bench::LoopQuality q = vpr::bench::loop_quality(data.truth, min_gap, r.hits);
    const double n = static_cast<double>(seq.images.size());
    char training[32] = "-";
    if (row.train_s >= 0) std::snprintf(training, sizeof training, "%.2f s", row.train_s);
    std::printf("%-40s %9.3f %8.3f %8.3f %8.3f %7.3f %9.3f %10s\n", row.label.c_str(), r.ms_per_frame(),
                1e3 * r.query_s / n, 1e3 * r.add_s / n, 1e3 * r.train_s / n, q.max_f1, q.recall_at_full_precision,
                training);
    if (row.spec.find("vocabulary=") == std::string::npos) {  // trained inside: what the early frames lose
      std::size_t first = 0, before = 0;
      while (first < r.hits.size() && r.hits[first].empty()) ++first;
      for (std::size_t f = 0; f < std::min(first, r.hits.size()); ++f)
        for (std::size_t p = 0; p < f; ++p)
          if (vpr::bench::loop_label(data.truth, f, p, min_gap) == vpr::bench::LoopLabel::loop) ++before;
      std::printf(
          "  first hit at frame %zu; %zu of the %zu loop pairs query earlier frames (the most recall left: %.3f)\n",
          first, before, q.loop_pairs,
          q.loop_pairs ? 1.0 - static_cast<double>(before) / static_cast<double>(q.loop_pairs) : 0.0);
    }
    std::fflush(stdout);
    return q;
  };
  const auto inside_label = [](const std::string& spec) {
    return spec == "bow" ? std::string("vocabulary trained inside the protocol") : "inside: " + spec;
  };
  if (inside_only) {  // only the vocabularies trained inside the protocol, one row per --inside spec
    print_header();
    for (const std::string& spec : inside_specs) run_row({inside_label(spec), spec, "vocabulary", -1});
    return 0;
  }
  // Vocabulary training on every descriptor.
  vpr::search::bow::Vocabulary voc[2];
  double train_s[2] = {0, 0};
  for (unsigned t = 1; t <= 2; ++t) {
    vpr::search::bow::TrainOptions o = base;
    o.threads = t;
    t0 = now();
    voc[t - 1] = vpr::search::bow::Vocabulary::train(metric, layout, rows.data(), rows.rows(), offsets, o);
    train_s[t - 1] = now() - t0;
    std::printf("training k=10 L=6 on %zu descriptors, %u thread%s: %.2f s (%zu nodes, %zu words)\n", rows.rows(), t,
                t == 1 ? "" : "s", train_s[t - 1], voc[t - 1].nodes(), voc[t - 1].words());
  }
  std::printf("  identical trees for 1 and 2 threads: %s; target <= %.1f s on one thread: %s\n",
              voc[0] == voc[1] ? "yes" : "NO", kTargetTrainS, train_s[0] <= kTargetTrainS ? "met" : "NOT met");
  const std::string path = "/tmp/bench_bow." + std::to_string(::getpid()) + ".voc";
  voc[0].save(path);
  t0 = now();
  const auto loaded = vpr::search::bow::Vocabulary::load(path, metric, layout);
  std::printf("  saved and loaded it (binary) in %.1f ms\n", 1e3 * (now() - t0));
  const std::string ref_path = path + ".txt";
  double ref_s = 0;
  if (reference) {
    vpr::bench::ReferenceOptions ro;
    ro.seed = base.seed;
    std::uint32_t most = 0;
    t0 = now();
    const std::string text = vpr::bench::reference_vocabulary_text(rows.data(), rows.rows(), metric.row_words(),
                                                                   seq.header.descriptor_bits, offsets, ro, &most);
    ref_s = now() - t0;
    std::ofstream(ref_path) << text;
    const auto rv = vpr::search::bow::Vocabulary::load(ref_path, metric, layout);
    std::printf(
        "reference trainer (DBoW2's algorithm as described, to convergence): %.2f s (%zu nodes, %zu words, at most %u "
        "Lloyd iterations in a node); ours on one thread is %.1fx faster\n",
        ref_s, rv.nodes(), rv.words(), most, ref_s / train_s[0]);
  }
  const std::string big = path + ".full";
  write_full_vocabulary(big, layout);
  t0 = now();
  const auto full = vpr::search::bow::Vocabulary::load(big, metric, layout);
  std::printf("loading a full k=10 L=6 vocabulary (%zu nodes, %zu words): %.1f ms\n\n", full.nodes(), full.words(),
              1e3 * (now() - t0));
  std::remove(big.c_str());

  std::vector<Row> table;
  if (reference)
    table.push_back({"reference vocabulary (text import)", "bow:vocabulary=" + ref_path, "vocabulary", ref_s});
  table.push_back({"our vocabulary (vpr-index's training)", "bow:vocabulary=" + path, "vocabulary", train_s[0]});
  table.push_back({"our vocabulary, associations", "bow:vocabulary=" + path, "associations", train_s[0]});
  if (inside)
    for (const std::string& spec : inside_specs) table.push_back({inside_label(spec), spec, "vocabulary", -1});
  // A vocabulary that has not seen the later frames: trained on the first half only.
  const std::string half_path = path + ".half";
  {
    const std::size_t half = offsets[seq.images.size() / 2];
    std::vector<std::uint64_t> half_offsets(offsets.begin(),
                                            offsets.begin() + static_cast<std::ptrdiff_t>(seq.images.size() / 2 + 1));
    vpr::search::bow::Vocabulary::train(metric, layout, rows.data(), half, half_offsets, base).save(half_path);
    table.push_back({"our vocabulary of the first half's frames", "bow:vocabulary=" + half_path, "vocabulary", -1});
  }
  print_header();
  std::vector<vpr::bench::LoopQuality> quality;
  for (const Row& row : table) quality.push_back(run_row(row));
  std::printf(
      "  %zu loop pairs; DBoW2 (quoted from issue 21, another sequence): 2.82 ms/frame, max F1 0.993, R@100%%P "
      "0.982 on its vocabulary, 27.5 s training\n",
      quality.front().loop_pairs);
  bool met = train_s[0] <= kTargetTrainS;
  if (reference) {
    const bool q = quality[1].max_f1 >= quality[0].max_f1 - 0.01 &&
                   quality[1].recall_at_full_precision >= quality[0].recall_at_full_precision - 0.01;
    std::printf("  our vocabulary within 0.01 of the reference's max F1 and R@100%%P: %s\n", q ? "yes" : "NO");
    met = met && q;
  }
  // --seeds N: the spread over the vocabulary seeds 0..N-1 (ours, and the reference unless --no-reference).
  for (std::uint64_t sd = 0; sd < seeds; ++sd) {
    vpr::search::bow::TrainOptions o = base;
    o.seed = sd;
    t0 = now();
    vpr::search::bow::Vocabulary::train(metric, layout, rows.data(), rows.rows(), offsets, o).save(path);
    const double ours_s = now() - t0;
    const auto quality_of = [&](const std::string& file) {
      auto index = vpr::search::create_index("bow:vocabulary=" + file, seq.header);
      vpr::search::QueryOptions qo;
      qo.threshold = threshold;
      return vpr::bench::loop_quality(data.truth, min_gap,
                                      vpr::bench::run_incremental(*index, seq.images, qo, min_gap).hits);
    };
    const vpr::bench::LoopQuality q = quality_of(path);
    std::printf("seed %llu: ours max F1 %.3f R@100%%P %.3f (%.2f s)", static_cast<unsigned long long>(sd), q.max_f1,
                q.recall_at_full_precision, ours_s);
    if (reference) {
      vpr::bench::ReferenceOptions ro;
      ro.seed = sd;
      t0 = now();
      std::ofstream(ref_path) << vpr::bench::reference_vocabulary_text(rows.data(), rows.rows(), metric.row_words(),
                                                                       seq.header.descriptor_bits, offsets, ro);
      const double rs = now() - t0;
      const vpr::bench::LoopQuality r = quality_of(ref_path);
      std::printf("; reference max F1 %.3f R@100%%P %.3f (%.2f s)", r.max_f1, r.recall_at_full_precision, rs);
    }
    std::printf("\n");
  }
  std::remove(path.c_str());
  std::remove(half_path.c_str());
  std::remove(ref_path.c_str());
  std::printf("\ntarget %s\n", met ? "met" : "NOT met");
  return 0;
}

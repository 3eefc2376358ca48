// bench_hbst: HBST (lib/vpr/search/hbst) on the paper's incremental protocol at KITTI scale
// (Schlegel & Grisetti 2019, sec. IV-D): for every frame of a 454 x 1000 ORB sequence (tests/bench/bench_data.hpp)
// query it against the index at threshold_from_ratio(0.1, 256) = 24, then add it, then train. Reports
// per leaf size:
//   - mean milliseconds per frame of query + add + train (one thread, wall clock; the median of
//     --runs R runs of the whole sequence, default 3), and each part;
//   - completeness: the fraction of the exact matches (pairs of query descriptor and earlier database
//     image with some descriptor of that image within the threshold) that HBST reports, over every
//     10th frame (--every N); the exact pairs come from a brute force with the runtime-dispatched
//     Hamming kernels, run in the same process (its time is reported as the exact peer);
//   - bytes per stored descriptor (memory_bytes() / descriptors()) and the tree's shape;
// and prints them against the original HBST library (srrg_hbst) measured once on this machine kind
// (5.5 ms per frame, completeness 0.27 at leaf 50). Target: <= 2.5 ms per frame at
// completeness >= 0.27. With --loop the data is the loop sequence of real warped images
// (loop_sequence.hpp; "different real images" then means different places), and each leaf size
// also reports max F1 and recall at 100% precision over its loop pairs (minimum gap 24).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <vpr/core/hamming.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"
#include "loop_sequence.hpp"

namespace {

constexpr double kPeerMsPerFrame = 5.5;     // HBST library (srrg_hbst), leaf 50, this machine kind
constexpr double kPeerCompleteness = 0.27;  // its fraction of the exact matches
constexpr double kTargetMs = 2.5;

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

[[noreturn]] void usage() {
  std::fprintf(stderr, "usage: bench_hbst [--runs R] [--every N] [--frames F] [--loop]\n");
  std::exit(2);
}

// exact[s][p]: for sampled frame s, the number of its descriptors with a descriptor of image p < s
// within the threshold.
std::vector<std::vector<std::uint32_t>> exact_matches(const vpr::bench::Sequence& seq,
                                                      const std::vector<std::size_t>& sampled, std::uint32_t threshold,
                                                      double& seconds, std::uint64_t& pairs) {
  const vpr::hamming::Kernel& k = vpr::hamming::active();
  std::vector<std::vector<std::uint32_t>> exact;
  std::vector<std::uint32_t> qb, qa, rb, ra;
  const double t0 = now();
  pairs = 0;
  for (std::size_t f : sampled) {
    const vpr::BitMatrix& q = seq.images[f].descriptors;
    const std::size_t nq = q.rows();
    qb.resize(nq);
    qa.resize(nq);
    std::vector<std::uint32_t> per(f, 0);
    for (std::size_t p = 0; p < f; ++p) {
      const vpr::BitMatrix& r = seq.images[p].descriptors;
      rb.resize(r.rows());
      ra.resize(r.rows());
      k.nearest(q.data(), nq, q.stride_words(), r.data(), r.rows(), r.stride_words(), q.stride_words(), qb.data(),
                qa.data(), rb.data(), ra.data(), threshold);
      std::uint32_t c = 0;
      for (std::size_t i = 0; i < nq; ++i) c += qb[i] <= threshold ? 1U : 0U;
      per[p] = c;
      pairs += nq * r.rows();
    }
    exact.push_back(std::move(per));
  }
  seconds = now() - t0;
  return exact;
}

struct Result {
  double ms = 0, query_ms = 0, add_ms = 0, train_ms = 0;
  std::uint64_t found = 0, exact = 0;
  std::uint64_t found_cross = 0, exact_cross = 0;  // pairs of frames copied from different real images
  std::uint64_t bytes = 0, descriptors = 0;
  std::string stats;
};

Result run_protocol(const vpr::bench::Sequence& seq, const std::string& spec, std::uint32_t threshold,
                    const std::vector<std::size_t>& sampled, const std::vector<std::vector<std::uint32_t>>& exact) {
  auto index = vpr::search::create_index(spec, seq.header);
  vpr::search::QueryOptions options;
  options.threshold = threshold;
  Result r;
  vpr::bench::StepTimes times;
  std::size_t next = 0;
  for (std::size_t f = 0; f < seq.images.size(); ++f) {
    const std::vector<vpr::search::Hit> hits = vpr::bench::incremental_step(*index, seq.images[f], options, times);
    if (next < sampled.size() && sampled[next] == f) {
      const std::vector<std::uint32_t>& e = exact[next];
      for (const auto& h : hits) {
        if (h.matches > e[h.image]) {
          std::fprintf(stderr, "bench_hbst: frame %zu image %u: %u matches reported, only %u exist\n", f, h.image,
                       h.matches, e[h.image]);
          std::exit(1);
        }
        r.found += h.matches;
        if (seq.source[h.image] != seq.source[f]) r.found_cross += h.matches;
      }
      for (std::size_t p = 0; p < e.size(); ++p) {
        r.exact += e[p];
        if (seq.source[p] != seq.source[f]) r.exact_cross += e[p];
      }
      ++next;
    }
  }
  const double n = static_cast<double>(seq.images.size());
  r.query_ms = 1e3 * times.query / n;
  r.add_ms = 1e3 * times.add / n;
  r.train_ms = 1e3 * times.train / n;
  r.ms = r.query_ms + r.add_ms + r.train_ms;
  r.bytes = index->memory_bytes();
  r.descriptors = index->descriptors();
  r.stats = index->stats().dump();
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3;
  std::size_t every = 10, frames = 454;
  bool loop = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--loop") {
      loop = true;
      continue;
    }
    if (i + 1 >= argc) usage();
    if (a == "--runs")
      runs = std::max(1, std::atoi(argv[++i]));
    else if (a == "--every")
      every = static_cast<std::size_t>(std::max<long>(1, std::atol(argv[++i])));
    else if (a == "--frames")
      frames = static_cast<std::size_t>(std::max<long>(2, std::atol(argv[++i])));
    else
      usage();
  }

  double t0 = now();
  const vpr::bench::LoopData data = vpr::bench::benchmark_sequence(loop, frames);
  const vpr::bench::Sequence& seq = data.sequence;
  const double build_s = now() - t0;
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, seq.header.augmented_bits());
  std::printf(
      "bench_hbst: incremental protocol (query, add, train per frame), %zu frames x 1000 %s-%u descriptors, "
      "threshold %u (distance <= %u), one thread, kernel %s\n",
      seq.images.size(), seq.header.descriptor.c_str(), seq.header.descriptor_bits, threshold, threshold,
      vpr::hamming::active().name);
  std::printf("sequence: %s, built in %.2f s\n", vpr::bench::describe_sequence(loop), build_s);

  std::vector<std::size_t> sampled;
  for (std::size_t f = every; f < seq.images.size(); f += every) sampled.push_back(f);
  double bf_s = 0;
  std::uint64_t bf_pairs = 0;
  const auto exact = exact_matches(seq, sampled, threshold, bf_s, bf_pairs);
  // Brute force per frame of the whole protocol at the measured pair rate.
  std::uint64_t all_pairs = 0;
  for (std::size_t f = 0; f < seq.images.size(); ++f) all_pairs += 1000ULL * 1000ULL * f;
  const double bf_ms = 1e3 * bf_s / static_cast<double>(bf_pairs) * static_cast<double>(all_pairs) /
                       static_cast<double>(seq.images.size());
  std::printf(
      "exact peer: brute force over %zu sampled frames (every %zu-th), %.2f G pairs/s, %.1f ms per frame "
      "on the whole protocol\n\n",
      sampled.size(), every, static_cast<double>(bf_pairs) / bf_s * 1e-9, bf_ms);

  std::printf("%-22s %9s %8s %8s %8s %13s %11s %10s %12s\n", "method", "ms/frame", "query", "add", "train",
              "completeness", "bytes/desc", "speed-up", "vs brute");
  bool met = true;
  for (const int leaf : {50, 100}) {
    const std::string spec = "hbst:leaf=" + std::to_string(leaf) + ",delta=0.1";
    std::vector<Result> results;
    for (int r = 0; r < runs; ++r) results.push_back(run_protocol(seq, spec, threshold, sampled, exact));
    std::sort(results.begin(), results.end(), [](const Result& a, const Result& b) { return a.ms < b.ms; });
    const Result& m = results[results.size() / 2];
    const double completeness = static_cast<double>(m.found) / static_cast<double>(m.exact);
    std::printf("%-22s %9.3f %8.3f %8.3f %8.3f %13.4f %11.1f %9.2fx %11.0fx\n", spec.c_str(), m.ms, m.query_ms,
                m.add_ms, m.train_ms, completeness, static_cast<double>(m.bytes) / static_cast<double>(m.descriptors),
                kPeerMsPerFrame / m.ms, bf_ms / m.ms);
    std::printf(
        "  runs (ms/frame): min %.3f max %.3f; found %llu of %llu exact matches; between frames of different "
        "real images: %llu of %llu (completeness %.4f)\n  tree %s\n",
        results.front().ms, results.back().ms, static_cast<unsigned long long>(m.found),
        static_cast<unsigned long long>(m.exact), static_cast<unsigned long long>(m.found_cross),
        static_cast<unsigned long long>(m.exact_cross),
        static_cast<double>(m.found_cross) / static_cast<double>(std::max<std::uint64_t>(1, m.exact_cross)),
        m.stats.c_str());
    if (loop) {  // the incremental protocol with minimum gap 24 on the loop pairs (bench_bow's measure)
      vpr::search::QueryOptions o;
      o.threshold = threshold;
      vpr::bench::report_loop_quality(spec, data, o);
    }
    if (leaf == 50) {
      std::printf(
          "  vs the HBST library at leaf 50 (%.1f ms/frame, completeness %.2f): %.2fx faster, completeness "
          "ratio %.2f; target <= %.1f ms at >= %.2f: %s\n",
          kPeerMsPerFrame, kPeerCompleteness, kPeerMsPerFrame / m.ms, completeness / kPeerCompleteness, kTargetMs,
          kPeerCompleteness, m.ms <= kTargetMs && completeness >= kPeerCompleteness ? "met" : "NOT met");
      met = met && m.ms <= kTargetMs && completeness >= kPeerCompleteness;
    }
  }
  std::printf(
      "\n(speed-up: the HBST library's %.1f ms/frame at leaf 50 / ours; vs brute: the exact peer's ms/frame / ours)\n",
      kPeerMsPerFrame);
  std::printf("target %s\n", met ? "met" : "NOT met");
  return 0;
}

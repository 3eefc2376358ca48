// bench_lsh: multi-probe LSH (lib/vpr/search/lsh) on the paper's incremental protocol at KITTI scale
// (Schlegel & Grisetti 2019, sec. IV-D): for every frame of a 454 x 1000 ORB sequence (tests/bench/bench_data.hpp)
// query it against the index at threshold_from_ratio(0.1, 256) = 24, then add it, then train.
// Reports:
//   - mean milliseconds per frame of query + add + train (one thread, wall clock; the median of
//     --runs R runs of the whole sequence, default 1), and each part;
//   - completeness: the fraction of the exact matches (pairs of query descriptor and earlier database
//     image with some descriptor of that image within the threshold) that LSH reports, over every
//     10th frame (--every N); the exact pairs come from the bf index (score "nearest", limit = the
//     frame) in the same process;
//   - the peer in the same run: OpenCV's FLANN LSH, cv::FlannBasedMatcher with LshIndexParams(10, 20,
//     2), rebuilt for each frame from all earlier frames (as the paper's benchmark did: add, train,
//     knnMatch) on every --flann-every-th frame (default 50; it is slow). FLANN has no radius search and
//     may return fewer than k neighbours (OpenCV 4.6's FLANN): a query descriptor votes for every image
//     among its k nearest (--k, default 50) within the threshold. Its ms per frame is the mean over
//     those frames (uniform over the sequence, so an estimate of the protocol's mean), completeness over
//     the same frames for both;
// and prints the ratio. Target: <= 100 ms per frame at equal or better completeness than FLANN.
// --loop: the data is the loop sequence of real warped images (loop_sequence.hpp), and LSH also
// reports max F1 and recall at 100% precision over the loop pairs (minimum gap 24; FLANN runs on a
// sample of the frames only, so it has no such figures).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

#include <vpr/core/hamming.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"
#include "loop_sequence.hpp"

namespace {

constexpr double kTargetMs = 100.0;

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

[[noreturn]] void usage() {
  std::fprintf(stderr,
               "usage: bench_lsh [--runs R] [--every N] [--flann-every M] [--k K] [--frames F] [--spec SPEC] "
               "[--loop]\n");
  std::exit(2);
}

cv::Mat to_mat(const vpr::BitMatrix& d) {
  cv::Mat m(static_cast<int>(d.rows()), static_cast<int>(d.row_bytes()), CV_8U);
  for (std::size_t r = 0; r < d.rows(); ++r) std::memcpy(m.ptr(static_cast<int>(r)), d.row(r), d.row_bytes());
  return m;
}

struct Result {
  double ms = 0, query_ms = 0, add_ms = 0, train_ms = 0;
  std::uint64_t found = 0, exact = 0;              // over the sampled frames
  std::uint64_t found_flann = 0, exact_flann = 0;  // over FLANN's frames
  std::uint64_t bytes = 0, descriptors = 0;
  std::string stats;
};

// exact[s][p]: for sampled frame s, its descriptors with a descriptor of image p < s within the threshold.
Result run_protocol(const vpr::bench::Sequence& seq, const std::string& spec, std::uint32_t threshold,
                    const std::vector<std::size_t>& sampled, const std::vector<std::vector<std::uint32_t>>& exact,
                    std::size_t flann_every) {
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
      std::uint64_t found = 0, all = 0;
      for (const auto& h : hits) {
        if (h.matches > e[h.image]) {
          std::fprintf(stderr, "bench_lsh: frame %zu image %u: %u matches reported, only %u exist\n", f, h.image,
                       h.matches, e[h.image]);
          std::exit(1);
        }
        found += h.matches;
      }
      for (std::uint32_t c : e) all += c;
      r.found += found;
      r.exact += all;
      if (f % flann_every == 0) {
        r.found_flann += found;
        r.exact_flann += all;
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
  int runs = 1;
  std::size_t every = 10, flann_every = 50, frames = 454;
  int k = 50;
  std::string spec = "lsh:tables=10,key=20,probe=2";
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
    else if (a == "--flann-every")
      flann_every = static_cast<std::size_t>(std::max<long>(1, std::atol(argv[++i])));
    else if (a == "--k")
      k = std::max(1, std::atoi(argv[++i]));
    else if (a == "--frames")
      frames = static_cast<std::size_t>(std::max<long>(2, std::atol(argv[++i])));
    else if (a == "--spec")
      spec = argv[++i];
    else
      usage();
  }
  if (flann_every % every != 0) {
    std::fprintf(stderr, "bench_lsh: --flann-every must be a multiple of --every\n");
    return 2;
  }

  double t0 = now();
  const vpr::bench::LoopData data = vpr::bench::benchmark_sequence(loop, frames);
  const vpr::bench::Sequence& seq = data.sequence;
  const double build_s = now() - t0;
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, seq.header.augmented_bits());
  std::printf(
      "bench_lsh: incremental protocol (query, add, train per frame), %zu frames x 1000 %s-%u descriptors, "
      "threshold %u (distance <= %u), one thread, kernel %s\n",
      seq.images.size(), seq.header.descriptor.c_str(), seq.header.descriptor_bits, threshold, threshold,
      vpr::hamming::active().name);
  std::printf("sequence: %s, built in %.2f s\n", vpr::bench::describe_sequence(loop), build_s);

  // Exact matches of the sampled frames: bf "nearest" (a query descriptor counts for an image when its
  // nearest descriptor there is within the threshold) limited to the earlier frames.
  std::vector<std::size_t> sampled;
  for (std::size_t f = every; f < seq.images.size(); f += every) sampled.push_back(f);
  t0 = now();
  std::vector<std::vector<std::uint32_t>> exact;
  {
    auto bf = vpr::search::create_index("bf", seq.header);
    for (const auto& img : seq.images) bf->add(img);
    vpr::search::QueryOptions o;
    o.threshold = threshold;
    o.score = "nearest";
    o.threads = 2;
    for (std::size_t f : sampled) {
      o.limit = f;
      std::vector<std::uint32_t> per(f, 0);
      for (const auto& h : bf->query(seq.images[f], o)) per[h.image] = h.matches;
      exact.push_back(std::move(per));
    }
  }
  std::printf("exact: bf over %zu sampled frames (every %zu-th), %.1f s on 2 threads\n\n", sampled.size(), every,
              now() - t0);

  // The peer: FLANN LSH rebuilt per frame on every flann_every-th frame.
  double flann_s = 0;
  std::uint64_t flann_found = 0, flann_exact = 0, flann_full = 0, flann_queries = 0;
  std::size_t flann_frames = 0;
  {
    std::vector<cv::Mat> mats;
    for (const auto& img : seq.images) mats.push_back(to_mat(img.descriptors));
    for (std::size_t s = 0; s < sampled.size(); ++s) {
      const std::size_t f = sampled[s];
      if (f % flann_every != 0) continue;
      const double a = now();
      cv::FlannBasedMatcher matcher(cv::makePtr<cv::flann::LshIndexParams>(10, 20, 2));
      matcher.add(std::vector<cv::Mat>(mats.begin(), mats.begin() + static_cast<std::ptrdiff_t>(f)));
      matcher.train();
      std::vector<std::vector<cv::DMatch>> matches;  // knnMatch appends: a fresh vector per frame
      matcher.knnMatch(mats[f], matches, k);
      const double b = now();
      flann_s += b - a;
      ++flann_frames;
      // A query descriptor votes once for every image among its neighbours within the threshold.
      std::vector<std::uint32_t> votes(f, 0);
      std::vector<std::size_t> last(f, SIZE_MAX);
      for (std::size_t i = 0; i < matches.size(); ++i) {
        ++flann_queries;
        if (matches[i].size() == static_cast<std::size_t>(k) &&
            matches[i].back().distance <= static_cast<float>(threshold))
          ++flann_full;  // k neighbours all within the threshold: k may have cut some off
        for (const cv::DMatch& m : matches[i]) {
          if (m.distance > static_cast<float>(threshold)) continue;
          const auto img = static_cast<std::size_t>(m.imgIdx);
          if (last[img] == i) continue;
          last[img] = i;
          ++votes[img];
        }
      }
      for (std::size_t p = 0; p < f; ++p) {
        if (votes[p] > exact[s][p]) {
          std::fprintf(stderr, "bench_lsh: FLANN frame %zu image %zu: %u votes, only %u exist\n", f, p, votes[p],
                       exact[s][p]);
          return 1;
        }
        flann_found += votes[p];
        flann_exact += exact[s][p];
      }
      std::printf("  flann frame %zu: %.0f ms\n", f, 1e3 * (b - a));
      std::fflush(stdout);
    }
  }
  const double flann_ms = 1e3 * flann_s / static_cast<double>(std::max<std::size_t>(1, flann_frames));
  const double flann_c =
      static_cast<double>(flann_found) / static_cast<double>(std::max<std::uint64_t>(1, flann_exact));

  std::vector<Result> results;
  for (int r = 0; r < runs; ++r) results.push_back(run_protocol(seq, spec, threshold, sampled, exact, flann_every));
  std::sort(results.begin(), results.end(), [](const Result& a, const Result& b) { return a.ms < b.ms; });
  const Result& m = results[results.size() / 2];
  const double c = static_cast<double>(m.found) / static_cast<double>(m.exact);
  const double c_f =
      static_cast<double>(m.found_flann) / static_cast<double>(std::max<std::uint64_t>(1, m.exact_flann));

  std::printf("\n%-34s %9s %8s %8s %8s %13s %15s %11s\n", "method", "ms/frame", "query", "add", "train", "completeness",
              "on FLANN frames", "bytes/desc");
  std::printf("%-34s %9.2f %8.2f %8.3f %8.3f %13.4f %15.4f %11.1f\n", spec.c_str(), m.ms, m.query_ms, m.add_ms,
              m.train_ms, c, c_f, static_cast<double>(m.bytes) / static_cast<double>(m.descriptors));
  const std::string peer = "FLANN LSH 10/20/2, knn k=" + std::to_string(k);
  std::printf("%-34s %9.1f %8s %8s %8s %13s %15.4f\n", peer.c_str(), flann_ms, "", "", "", "", flann_c);
  std::printf("  runs (ms/frame): min %.2f max %.2f; found %llu of %llu exact matches\n  index %s\n",
              results.front().ms, results.back().ms, static_cast<unsigned long long>(m.found),
              static_cast<unsigned long long>(m.exact), m.stats.c_str());
  std::printf(
      "  FLANN: %zu frames (every %zu-th, rebuilt per frame), found %llu of %llu; %llu of %llu query descriptors "
      "had all k neighbours within the threshold\n",
      flann_frames, flann_every, static_cast<unsigned long long>(flann_found),
      static_cast<unsigned long long>(flann_exact), static_cast<unsigned long long>(flann_full),
      static_cast<unsigned long long>(flann_queries));
  if (loop) {
    vpr::search::QueryOptions o;
    o.threshold = threshold;
    vpr::bench::report_loop_quality(spec, data, o);
  }
  const bool met = m.ms <= kTargetMs && c_f >= flann_c;
  std::printf(
      "\nspeed-up vs FLANN LSH: %.1fx (%.1f / %.2f ms per frame); completeness ratio on FLANN's frames %.3f "
      "(%.4f / %.4f)\ntarget <= %.0f ms per frame at completeness >= FLANN's: %s\n",
      flann_ms / m.ms, flann_ms, m.ms, c_f / std::max(1e-12, flann_c), c_f, flann_c, kTargetMs,
      met ? "met" : "NOT met");
  return 0;
}

// bench_bf: exact brute force ("bf") in the paper's incremental protocol at KITTI scale (454 frames x
// 1000 real ORB descriptors, bench_data.hpp): every frame is queried against all earlier frames, then
// added, then the index is trained; ms per frame of query + add + train, on one and two threads and
// with each Hamming kernel this CPU supports forced.
//
// The peer, measured in the same run on a sample of the same frames (every --sample-th, it is slow):
// OpenCV's cv::BFMatcher(NORM_HAMMING, crossCheck = true), one match() call per database image, as
// the paper's benchmark code did. For every sampled frame the number of cross-checked matches within
// the threshold must equal bf's per database image; otherwise the benchmark stops with exit status 1.
// The ratio is OpenCV's ms per sampled frame over bf's ms on the same frames.
//
// Options: --frames N (454), --per-image N (1000), --sample K (25), --runs R (3, the best is kept),
// --all-kernels (also the popcnt kernel, which takes minutes; by default avx2 and the best one),
// --loop: the data is the loop sequence of real warped images (loop_sequence.hpp, 1000 ORB per
// frame; --per-image is ignored), only the best kernel is timed, and bf also reports max F1 and
// recall at 100% precision over the loop pairs (minimum gap 24; OpenCV's cross-checked counts are
// asserted identical to bf's, so its quality is bf's).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/core/hamming.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"
#include "loop_sequence.hpp"

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

struct Run {
  double ms_per_frame = 0;                                  // all frames
  double ms_sampled = 0;                                    // mean over the sampled frames only
  std::vector<std::vector<vpr::search::Hit>> sampled_hits;  // per sampled frame
  std::uint64_t bytes = 0, descriptors = 0;
};

Run incremental(const vpr::bench::Sequence& seq, unsigned threads, std::size_t sample, std::uint32_t threshold) {
  auto index = vpr::search::create_index("bf", seq.header);
  vpr::search::QueryOptions opt;
  opt.threshold = threshold;
  opt.threads = threads;
  Run run;
  double total = 0, sampled = 0;
  std::size_t n_sampled = 0;
  for (std::size_t k = 0; k < seq.images.size(); ++k) {
    vpr::bench::StepTimes step;
    auto hits = vpr::bench::incremental_step(*index, seq.images[k], opt, step);
    const double ms = 1e3 * (step.query + step.add + step.train);
    total += ms;
    if (k % sample == 0) {
      sampled += ms;
      ++n_sampled;
      vpr::search::rank_hits(hits, 0);
      run.sampled_hits.push_back(std::move(hits));
    }
  }
  run.ms_per_frame = total / static_cast<double>(seq.images.size());
  run.ms_sampled = sampled / static_cast<double>(n_sampled);
  run.bytes = index->memory_bytes();
  run.descriptors = index->descriptors();
  return run;
}

cv::Mat to_mat(const vpr::ImageRecord& r) {
  cv::Mat m(static_cast<int>(r.size()), static_cast<int>(r.descriptors.row_bytes()), CV_8U);
  for (std::size_t i = 0; i < r.size(); ++i) r.descriptors.copy_row_bytes(i, m.ptr<std::uint8_t>(static_cast<int>(i)));
  return m;
}

// OpenCV on the sampled frames: per frame the per-image counts (as Hits, ranked) and the mean ms.
double opencv_sampled(const vpr::bench::Sequence& seq, std::size_t sample, std::uint32_t threshold,
                      std::vector<std::vector<vpr::search::Hit>>& out) {
  std::vector<cv::Mat> mats;
  for (const auto& r : seq.images) mats.push_back(to_mat(r));
  cv::BFMatcher matcher(cv::NORM_HAMMING, true);
  double total = 0;
  std::size_t n = 0;
  for (std::size_t k = 0; k < seq.images.size(); k += sample) {
    std::vector<vpr::search::Hit> hits;
    const auto t0 = Clock::now();
    std::vector<cv::DMatch> matches;
    for (std::size_t p = 0; p < k; ++p) {
      matches.clear();
      matcher.match(mats[k], mats[p], matches);
      std::uint32_t count = 0;
      for (const auto& m : matches)
        if (m.distance <= static_cast<float>(threshold)) ++count;
      if (count > 0)
        hits.push_back(
            {static_cast<std::uint32_t>(p), static_cast<double>(count) / static_cast<double>(mats[k].rows), count});
    }
    total += ms_since(t0);
    ++n;
    vpr::search::rank_hits(hits, 0);
    out.push_back(std::move(hits));
  }
  return total / static_cast<double>(n);
}

std::size_t arg(int argc, char** argv, const std::string& name, std::size_t fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (argv[i] == name) return static_cast<std::size_t>(std::strtoull(argv[i + 1], nullptr, 10));
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  const std::size_t frames = arg(argc, argv, "--frames", 454);
  const std::size_t per_image = arg(argc, argv, "--per-image", 1000);
  const std::size_t sample = std::max<std::size_t>(1, arg(argc, argv, "--sample", 25));
  const std::size_t runs = std::max<std::size_t>(1, arg(argc, argv, "--runs", 3));
  bool all_kernels = false;
  bool loop = false;
  for (int i = 1; i < argc; ++i) {
    all_kernels = all_kernels || std::string(argv[i]) == "--all-kernels";
    loop = loop || std::string(argv[i]) == "--loop";
  }
  cv::setNumThreads(1);
  std::setvbuf(stdout, nullptr, _IOLBF, 0);  // progress in a log file as it happens

  const vpr::bench::LoopData data = vpr::bench::benchmark_sequence(loop, frames, per_image);
  const vpr::bench::Sequence& seq = data.sequence;
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, seq.header.augmented_bits());
  std::printf("bench_bf: incremental protocol, %zu frames x %zu ORB descriptors (%u bits), threshold %u; %s\n",
              seq.images.size(), loop ? std::size_t{1000} : per_image, seq.header.descriptor_bits, threshold,
              vpr::bench::describe_sequence(loop));
  std::printf("cpu: %s; active kernel %s\n", vpr::hamming::cpu_features().c_str(), vpr::hamming::active().name);

  std::vector<std::vector<vpr::search::Hit>> cv_hits;
  const double cv_ms = opencv_sampled(seq, sample, threshold, cv_hits);
  std::printf("\n%-34s %12s %14s %10s\n", "method", "ms/frame", "ms (sampled)", "x OpenCV");
  std::printf("%-34s %12s %14.1f %10s\n", "OpenCV BFMatcher crossCheck, 1 thr", "-", cv_ms, "1.0");

  int status = 0;
  const std::string before = vpr::hamming::active().name;
  for (const vpr::hamming::Kernel* k : vpr::hamming::compiled()) {
    if (!vpr::hamming::supported(*k) || std::string(k->name) == "generic") continue;
    if (!all_kernels && std::string(k->name) != "avx2" && std::string(k->name) != before) continue;
    if (loop && std::string(k->name) != before) continue;
    vpr::hamming::select(k->name);
    for (unsigned threads : {1U, 2U}) {
      Run best;
      for (std::size_t r = 0; r < runs; ++r) {
        Run run = incremental(seq, threads, sample, threshold);
        if (r == 0 || run.ms_per_frame < best.ms_per_frame) best = std::move(run);
      }
      if (best.sampled_hits != cv_hits) {
        std::printf("MISMATCH: bf (%s, %u threads) and OpenCV disagree on the matches of a sampled frame\n", k->name,
                    threads);
        status = 1;
      }
      const std::string label = std::string("bf ") + k->name + ", " + std::to_string(threads) + " thr";
      std::printf("%-34s %12.2f %14.2f %10.1f\n", label.c_str(), best.ms_per_frame, best.ms_sampled,
                  cv_ms / best.ms_sampled);
      if (threads == 1 && std::string(k->name) == before)
        std::printf("  bytes per stored descriptor: %.1f\n",
                    static_cast<double>(best.bytes) / static_cast<double>(best.descriptors));
    }
  }
  vpr::hamming::select(before);
  if (loop) {
    vpr::search::QueryOptions o;
    o.threshold = threshold;
    std::printf("bf (%s, 1 thr) on the loop pairs:\n", before.c_str());
    vpr::bench::report_loop_quality("bf", data, o);
  }
  std::printf(
      "\ntargets (docs/performance.md): bf <= 25 ms/frame on 1 thread and <= 15 on 2 (AVX-512), >= 8x OpenCV with "
      "avx2\n");
  if (status == 0) std::printf("match counts per image identical to OpenCV on every sampled frame\n");
  return status;
}

// bench_mih: multi-index hashing (lib/vpr/search/mih) against brute force in the same run, on real
// ORB descriptors of the repository's images with jittered copies (bench_data.hpp), threshold
// threshold_from_ratio(0.1, 256) = 24, one thread:
// Times are CPU seconds of the process (the machine is shared).
//   1. KITTI scale (454 frames x 1000), the paper's incremental protocol: ms per frame (query + add +
//      train) of bf and mih, every frame's hits asserted identical; target mih <= 1/2 of bf.
//   2. Database scale (--sizes, default 10^4 10^5 10^6 10^7 stored descriptors in images of 1000):
//      one query image of 1000 descriptors (another jittered copy of a real image): ms per query of
//      bf, mih and hbst (leaf 50), build time (add + train), bytes per stored descriptor, mih's hits
//      asserted identical to bf's (both scores), hbst's completeness (its matches / bf's "nearest"
//      matches); targets at 10^7: mih <= 1/10 of bf per query, build <= 2x, memory <= 2x.
//   3. FAISS IndexBinaryMultiHash (16 hashes of 16 bits, nflip 1: exact at T = 24 by pigeonhole,
//      range_search radius T + 1, i.e. d <= T), when libfaiss-dev was found at configure time: time
//      per query and the fraction of the exact pairs it returns; else it says so. Only below --faiss-max
//      stored descriptors (default 10^6: it took 135 s per query there), and it says when it skips.
// --loop: stage 1 on the loop sequence of real warped images (loop_sequence.hpp, 1000 ORB per frame)
// instead of the jittered copies, and mih's max F1 and recall at 100% precision over its loop pairs
// (equal to bf's, mih being exact).
// Last, the cost of an independent random 8-byte read on this machine (random_read_ns), the floor
// under each probe and candidate of mih.
// --figure DIR writes DIR/mih-scale-ms.svg (ms per query image against database size, log10 axes)
// and DIR/mih-scale-hbst-completeness.svg.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/hamming.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/eval/plot.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"
#include "loop_sequence.hpp"

#if defined(VPR_HAVE_FAISS)
#include <faiss/IndexBinaryHash.h>
#include <faiss/impl/AuxIndexStructures.h>
#endif

namespace {

// CPU seconds of the process (one thread, FAISS's OpenMP included): on the shared 2-core machine
// wall time counts the other processes' turns, CPU time much less so.
double now() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

[[noreturn]] void usage() {
  std::fprintf(stderr,
               "usage: bench_mih [--frames F] [--sizes N,N,...] [--spec SPEC] [--hbst-max N] [--faiss-max N] "
               "[--no-kitti] [--loop] "
               "[--figure DIR]\n");
  std::exit(2);
}

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "bench_mih: %s\n", message.c_str());
  std::exit(1);
}

std::vector<vpr::search::Hit> ranked(const vpr::search::Index& index, const vpr::ImageRecord& q, std::uint32_t t,
                                     const std::string& score = "") {
  vpr::search::QueryOptions o;
  o.threshold = t;
  o.score = score;
  auto hits = index.query(q, o);
  vpr::search::rank_hits(hits, 0);
  return hits;
}

std::uint64_t matches(const std::vector<vpr::search::Hit>& hits) {
  std::uint64_t m = 0;
  for (const auto& h : hits) m += h.matches;
  return m;
}

// 1. The incremental protocol at KITTI scale.
void kitti(std::size_t frames, const std::string& spec, std::uint32_t threshold, bool loop) {
  const vpr::bench::LoopData data = vpr::bench::benchmark_sequence(loop, frames, 1000);
  const vpr::bench::Sequence& seq = data.sequence;
  std::vector<std::vector<vpr::search::Hit>> bf_hits;
  double ms[2] = {0, 0};
  const std::string specs[2] = {"bf", spec};
  for (int m = 0; m < 2; ++m) {
    auto index = vpr::search::create_index(specs[m], seq.header);
    vpr::search::QueryOptions options;
    options.threshold = threshold;
    vpr::bench::StepTimes times;
    double cpu = 0;
    for (std::size_t f = 0; f < seq.images.size(); ++f) {
      const double c0 = now();
      auto hits = vpr::bench::incremental_step(*index, seq.images[f], options, times);
      cpu += now() - c0;
      vpr::search::rank_hits(hits, 0);
      if (m == 0)
        bf_hits.push_back(std::move(hits));
      else if (hits != bf_hits[f])
        fail("frame " + std::to_string(f) + ": " + spec + " differs from bf");
    }
    const double n = static_cast<double>(seq.images.size());
    ms[m] = 1e3 * cpu / n;
    std::printf("  %-22s %8.2f CPU ms per frame (wall: query %.2f, add %.2f, train %.2f), %.1f bytes per descriptor\n",
                index->spec().c_str(), ms[m], 1e3 * times.query / n, 1e3 * times.add / n, 1e3 * times.train / n,
                static_cast<double>(index->memory_bytes()) / static_cast<double>(index->descriptors()));
    if (m == 1) std::printf("  %s stats: %s\n", spec.c_str(), index->stats().dump().c_str());
  }
  std::printf("  every frame's hits identical; mih / bf = %.3f (target <= 0.5: %s)\n", ms[1] / ms[0],
              ms[1] <= 0.5 * ms[0] ? "met" : "NOT met");
  if (loop) {
    vpr::search::QueryOptions options;
    options.threshold = threshold;
    std::printf("  %s on the loop pairs:\n", spec.c_str());
    vpr::bench::report_loop_quality(spec, data, options);
  }
}

struct Point {
  double n = 0, bf_ms = 0, mih_ms = 0, hbst_ms = -1, hbst_completeness = -1;
};

// 2. and 3. One database size.
Point scale(std::size_t n, const std::string& spec, std::uint32_t threshold, std::size_t hbst_max,
            std::size_t faiss_max) {
  const std::size_t images = std::max<std::size_t>(1, n / 1000);
  const vpr::bench::ScaleData data = vpr::bench::scale_data(images, 1000, 1);
  vpr::ImageRecord query;
  vpr::bench::for_each_frame(
      data,
      [&](vpr::ImageRecord&& frame, std::size_t) {
        if (frame.id < images / 2) return true;
        query = std::move(frame);
        return false;
      },
      2);
  std::printf("database %zu descriptors (%zu images x 1000), one query image of %zu descriptors\n", images * 1000,
              images, query.size());
  Point p;
  p.n = static_cast<double>(images * 1000);
  std::vector<vpr::search::Hit> bf_mutual, bf_nearest;
  double bf_build = 0, bf_bytes = 0, bf_query = 0;
  for (const std::string& s : {std::string("bf"), spec, std::string("hbst")}) {
    if (s == "hbst" && images * 1000 > hbst_max) continue;
    double t0 = now();
    auto index = vpr::search::create_index(s, data.header);
    vpr::bench::for_each_frame(data, [&](vpr::ImageRecord&& frame, std::size_t) {
      index->add(frame);
      return true;
    });
    index->train();
    const double build = now() - t0;
    // The query: the best of 3 runs (1 above 10^6 descriptors for bf).
    const int runs = s == "bf" && n > 1000000 ? 1 : 3;
    double best = 1e300;
    std::vector<vpr::search::Hit> hits;
    for (int r = 0; r < runs; ++r) {
      t0 = now();
      hits = ranked(*index, query, threshold);
      best = std::min(best, now() - t0);
    }
    const double bytes = static_cast<double>(index->memory_bytes()) / static_cast<double>(index->descriptors());
    std::printf("  %-22s query %9.2f ms   build %7.2f s   %6.1f bytes per descriptor   %llu matches\n",
                index->spec().c_str(), 1e3 * best, build, bytes, static_cast<unsigned long long>(matches(hits)));
    if (s == "bf") {
      bf_mutual = hits;
      bf_nearest = ranked(*index, query, threshold, "nearest");
      bf_build = build;
      bf_bytes = bytes;
      bf_query = best;
      p.bf_ms = 1e3 * best;
    } else if (s == spec) {
      if (hits != bf_mutual || ranked(*index, query, threshold, "nearest") != bf_nearest)
        fail(spec + " differs from bf at " + std::to_string(n));
      p.mih_ms = 1e3 * best;
      std::printf("  %s stats: %s\n", spec.c_str(), index->stats().dump().c_str());
      std::printf("  identical to bf (mutual and nearest); mih / bf: query %.4f (1/%.1f), build %.2fx, memory %.2fx\n",
                  best / bf_query, bf_query / best, build / bf_build, bytes / bf_bytes);
    } else {
      p.hbst_ms = 1e3 * best;
      p.hbst_completeness =
          static_cast<double>(matches(hits)) / static_cast<double>(std::max<std::uint64_t>(1, matches(bf_nearest)));
      std::printf("  hbst completeness %.3f (its matches / bf's nearest-neighbour matches within T)\n",
                  p.hbst_completeness);
    }
  }
#if defined(VPR_HAVE_FAISS)
  if (images * 1000 >= faiss_max) {
    std::printf("  FAISS peer: skipped at %zu stored descriptors (--faiss-max %zu; it took 135 s per query at 10^6)\n",
                images * 1000, faiss_max);
  } else {
    std::vector<std::uint8_t> codes;
    codes.reserve(images * 1000 * 32);
    vpr::bench::for_each_frame(data, [&](vpr::ImageRecord&& frame, std::size_t) {
      for (std::size_t r = 0; r < frame.size(); ++r) {
        const auto* w = reinterpret_cast<const std::uint8_t*>(frame.descriptors.row(r));
        codes.insert(codes.end(), w, w + 32);
      }
      return true;
    });
    std::vector<std::uint8_t> q;
    for (std::size_t r = 0; r < query.size(); ++r) {
      const auto* w = reinterpret_cast<const std::uint8_t*>(query.descriptors.row(r));
      q.insert(q.end(), w, w + 32);
    }
    const std::size_t nb = codes.size() / 32, nq = query.size();
    // The exact pairs within T, by brute force (the active kernel).
    std::uint64_t exact = 0;
    std::vector<std::uint32_t> d(nb);
    for (std::size_t i = 0; i < nq; ++i) {
      vpr::hamming::active().one_to_many(query.descriptors.row(i), reinterpret_cast<const std::uint64_t*>(codes.data()),
                                         nb, 4, 4, d.data());
      for (std::uint32_t x : d) exact += x <= threshold ? 1 : 0;
    }
    double t0 = now();
    faiss::IndexBinaryMultiHash index(256, 16, 16);
    index.nflip = 1;
    index.add(static_cast<faiss::IndexBinary::idx_t>(nb), codes.data());
    const double build = now() - t0;
    double best = 1e300;
    std::uint64_t found = 0;
    for (int r = 0; r < 3; ++r) {
      faiss::RangeSearchResult result(static_cast<faiss::IndexBinary::idx_t>(nq));
      t0 = now();
      index.range_search(static_cast<faiss::IndexBinary::idx_t>(nq), q.data(), static_cast<int>(threshold) + 1,
                         &result);
      best = std::min(best, now() - t0);
      found = result.lims[nq];
    }
    std::printf(
        "  FAISS IndexBinaryMultiHash(256, 16, 16), nflip 1: range search %.2f ms (mih / FAISS %.3f), build "
        "%.2f s, %llu of %llu exact pairs (%.4f)\n",
        1e3 * best, p.mih_ms / (1e3 * best), build, static_cast<unsigned long long>(found),
        static_cast<unsigned long long>(exact),
        exact == 0 ? 1.0 : static_cast<double>(found) / static_cast<double>(exact));
  }
#else
  (void)faiss_max;
  std::printf("  FAISS peer: not built (libfaiss-dev was not found when this benchmark was configured)\n");
#endif
  return p;
}

// CPU nanoseconds per independent random 8-byte read from an array of `bytes` (the indices drawn
// beforehand, so the reads overlap as the core allows): the floor under each of mih's probes and
// candidates, against which bf streams (docs/performance.md, "Where the time goes").
double random_read_ns(std::size_t bytes) {
  std::vector<std::uint64_t> a(bytes / 8);
  for (std::size_t i = 0; i < a.size(); ++i) a[i] = i;
  std::mt19937_64 rng(1);
  std::vector<std::uint32_t> at(std::size_t{1} << 22);
  for (auto& x : at) x = static_cast<std::uint32_t>(rng() % a.size());
  std::uint64_t sum = 0;
  const double t0 = now();
  for (std::uint32_t x : at) sum += a[x];
  const double t = now() - t0;
  if (sum == 0) std::printf(" ");  // keeps the reads
  return 1e9 * t / static_cast<double>(at.size());
}

void write_file(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) fail("cannot write " + path);
}

}  // namespace

int main(int argc, char** argv) {
  setenv("OMP_NUM_THREADS", "1", 0);  // FAISS's OpenMP: one thread, as the others
  std::size_t frames = 454, hbst_max = 10000000, faiss_max = 1000000;
  std::vector<std::size_t> sizes{10000, 100000, 1000000, 10000000};
  std::string spec = "mih", figure;
  bool run_kitti = true, loop = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--no-kitti") {
      run_kitti = false;
      continue;
    }
    if (a == "--loop") {
      loop = true;
      continue;
    }
    if (i + 1 >= argc) usage();
    const std::string v = argv[++i];
    if (a == "--frames") {
      frames = vpr::parse_number<std::size_t>(v).value_or(0);
      if (frames < 2) usage();
    } else if (a == "--sizes") {
      sizes.clear();
      for (const std::string& s : vpr::split(v, ',')) {
        const auto x = vpr::parse_number<double>(s);  // 1e7 or 10000000
        if (!x || *x < 1000) usage();
        sizes.push_back(static_cast<std::size_t>(*x));
      }
    } else if (a == "--spec") {
      spec = v;
    } else if (a == "--hbst-max") {
      const auto x = vpr::parse_number<double>(v);
      if (!x) usage();
      hbst_max = static_cast<std::size_t>(*x);
    } else if (a == "--faiss-max") {
      const auto x = vpr::parse_number<double>(v);
      if (!x) usage();
      faiss_max = static_cast<std::size_t>(*x);
    } else if (a == "--figure") {
      figure = v;
    } else {
      usage();
    }
  }
  const std::uint32_t threshold = vpr::search::threshold_from_ratio(0.1, 256);
  std::printf(
      "bench_mih: real ORB-256 descriptors of tests/data (stage 1 with --loop: the loop sequence; else and stage 2: "
      "jittered copies), threshold %u, one thread, "
      "kernel %s\n",
      threshold, vpr::hamming::active().name);
  if (run_kitti) {
    std::printf("KITTI scale: incremental protocol, %zu frames x 1000, %s\n", frames,
                vpr::bench::describe_sequence(loop));
    kitti(frames, spec, threshold, loop);
  }
  std::vector<Point> points;
  for (std::size_t n : sizes) points.push_back(scale(n, spec, threshold, hbst_max, faiss_max));
  std::printf("machine: independent random 8-byte reads %.2f ns each over 32 MB, %.2f ns over 400 MB (CPU time)\n",
              random_read_ns(std::size_t{32} << 20), random_read_ns(std::size_t{400} << 20));
  if (!figure.empty() && !points.empty()) {
    std::vector<vpr::eval::Series> ms{{"bf", {}}, {spec, {}}, {"hbst (approximate)", {}}};
    std::vector<vpr::eval::Series> completeness{{"hbst", {}}};
    for (const Point& p : points) {
      const double x = std::log10(p.n);
      ms[0].points.push_back({x, std::log10(p.bf_ms)});
      ms[1].points.push_back({x, std::log10(p.mih_ms)});
      if (p.hbst_ms > 0) {
        ms[2].points.push_back({x, std::log10(p.hbst_ms)});
        completeness[0].points.push_back({x, p.hbst_completeness});
      }
    }
    write_file(figure + "/mih-scale-ms.svg",
               vpr::eval::svg_plot(ms, "Time per query image (1000 ORB-256, T = 24, one thread)",
                                   "log10 database descriptors", "log10 ms per query image", false));
    write_file(figure + "/mih-scale-hbst-completeness.svg",
               vpr::eval::svg_plot(completeness, "hbst completeness (mih and bf: 1)", "log10 database descriptors",
                                   "fraction of bf's matches found", false));
    std::printf("figures: %s/mih-scale-ms.svg, %s/mih-scale-hbst-completeness.svg\n", figure.c_str(), figure.c_str());
  }
  return 0;
}

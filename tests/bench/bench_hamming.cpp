// bench_hamming: exhaustive Hamming distances between Q query strings and N database strings (256 and
// 512 bits by default), single thread, for every kernel this CPU supports, against OpenCV's
// cv::BFMatcher(NORM_HAMMING) in the same run on the same data.
//
// Two figures per kernel, in pairs (query, row) per second:
//   distances   many_to_many (one_to_many for Q = 1) over the whole database in chunks of
//               kChunkRows rows, each chunk's Q x kChunkRows distances written to a buffer that stays
//               in cache (how a search consumes them);
//   best match  the same plus the nearest row of every query, i.e. the work BFMatcher::match does.
// The ratio column divides by BFMatcher::match's pairs/s. Every kernel's best matches must equal
// OpenCV's distances, and a sample of its distances must equal cv::norm(NORM_HAMMING); otherwise the
// benchmark stops with a message and exit status 1.
//
// Then Kernel::nearest (mutual nearest neighbours, the core of matching with a cross-check) the way a
// search calls it: once per database image of kImageRows rows, kImageQueries queries, over --images
// distinct images, against many_to_many writing the whole kImageQueries x kImageRows matrix per image,
// against the blocked path (detail::nearest_by_blocks over the kernel's many_to_many with the portable
// fold) and against cv::BFMatcher(NORM_HAMMING, crossCheck = true); and nearest with limit = bits / 10
// - 2 (a match threshold, as the exact search passes it), which kernels may use to skip far pairs. The
// data are random strings with near duplicates planted (random data have no close pairs): in every
// image, kPlantedRows rows are copies of distinct random queries with up to limit / 2 bits flipped. The
// mutual pairs of every kernel must equal OpenCV's matches (pairs and distances) on the first images,
// and the limited outputs must equal the unlimited ones cut at the limit.
//
// Times are the calling thread's CPU time (robust on a shared machine), --wall for wall-clock time.
// Options: --rows N (default 1048576), --queries 1,8,32,64, --bits 256,512, --images M (default 200),
// --max-runs R (default 5), --wall.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <time.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/core/bits.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/core/hamming_kernels.hpp>

namespace {

namespace hm = vpr::hamming;
using Words = std::vector<std::uint64_t, vpr::AlignedAllocator<std::uint64_t>>;

constexpr std::size_t kChunkRows = 1024;
// OpenCV's BFMatcher asserts on one train matrix of 2^18 rows or more: split the database.
constexpr std::size_t kCvTrainRows = std::size_t{1} << 17;
// One database image of the nearest section: its rows, and the query descriptors of one image.
constexpr std::size_t kImageRows = 1000;
constexpr std::size_t kImageQueries = 1000;
// Images whose mutual pairs are compared with OpenCV's cross-checked matches.
constexpr std::size_t kCheckedImages = 5;
// Rows per image of the nearest section that are near copies of queries (10% of the queries).
constexpr std::size_t kPlantedRows = kImageQueries / 10;
// Stop repeating a measurement once this much time was spent on it.
constexpr double kMinSeconds = 0.25;

bool g_wall = false;  // --wall

struct Options {
  std::size_t rows = std::size_t{1} << 20;
  std::vector<std::size_t> queries = {1, 8, 32, 64};
  std::vector<std::size_t> bits = {256, 512};
  std::size_t images = 200;
  int max_runs = 5;
};

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "bench_hamming: %s\n", message.c_str());
  std::exit(1);
}

std::vector<std::size_t> parse_list(const std::string& s, const char* option) {
  std::vector<std::size_t> v;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    char* end = nullptr;
    const unsigned long long x = std::strtoull(item.c_str(), &end, 10);
    if (item.empty() || *end != '\0' || x == 0) fail(std::string("bad value for ") + option + ": '" + s + "'");
    v.push_back(static_cast<std::size_t>(x));
  }
  if (v.empty()) fail(std::string("empty list for ") + option);
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf(
          "usage: bench_hamming [--rows N] [--queries 1,8,32,64] [--bits 256,512] [--images M] [--max-runs R] "
          "[--wall]\n");
      std::exit(0);
    }
    if (a == "--wall") {
      g_wall = true;
      continue;
    }
    if (i + 1 >= argc) fail("missing value for " + a);
    const std::string v = argv[++i];
    if (a == "--rows")
      o.rows = parse_list(v, "--rows").at(0);
    else if (a == "--queries")
      o.queries = parse_list(v, "--queries");
    else if (a == "--bits")
      o.bits = parse_list(v, "--bits");
    else if (a == "--images")
      o.images = parse_list(v, "--images").at(0);
    else if (a == "--max-runs")
      o.max_runs = static_cast<int>(parse_list(v, "--max-runs").at(0));
    else
      fail("unknown option " + a);
  }
  for (std::size_t b : o.bits)
    if (b % 64 != 0) fail("--bits must be multiples of 64 (random whole words, no padding)");
  return o;
}

// CPU time of the calling thread: everything measured here runs in this thread (OpenCV too, with
// cv::setNumThreads(1)), and unlike wall time it does not count time the thread spent descheduled
// on a busy machine. --wall switches to std::chrono::steady_clock.
struct ThreadCpuClock {
  using duration = std::chrono::nanoseconds;
  using rep = duration::rep;
  using period = duration::period;
  using time_point = std::chrono::time_point<ThreadCpuClock>;
  static constexpr bool is_steady = true;
  static time_point now() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return time_point(std::chrono::seconds(ts.tv_sec) + std::chrono::nanoseconds(ts.tv_nsec));
  }
};

template <class C, class F>
double seconds(F& f) {
  const auto t0 = C::now();
  f();
  return std::chrono::duration<double>(C::now() - t0).count();
}

// Fastest of up to max_runs runs of f (at least one), in seconds.
template <class F>
double time_best(int max_runs, F&& f) {
  double best = std::numeric_limits<double>::infinity();
  double spent = 0;
  for (int r = 0; r < max_runs && (r == 0 || spent < kMinSeconds); ++r) {
    const double s = g_wall ? seconds<std::chrono::steady_clock>(f) : seconds<ThreadCpuClock>(f);
    best = std::min(best, s);
    spent += s;
  }
  return best;
}

// Smallest of d[0, n): the consumer of a chunk of distances (what BFMatcher::match does with them).
std::uint32_t min_scalar(const std::uint32_t* d, std::size_t n) {
  std::uint32_t m = std::numeric_limits<std::uint32_t>::max();
  for (std::size_t j = 0; j < n; ++j) m = std::min(m, d[j]);
  return m;
}

#if defined(__x86_64__)
// The baseline x86-64 target has no unsigned 32-bit vector minimum; AVX2 has.
__attribute__((target("avx2"))) std::uint32_t min_avx2(const std::uint32_t* d, std::size_t n) {
  __m256i m = _mm256_set1_epi32(-1);
  std::size_t j = 0;
  for (; j + 8 <= n; j += 8) m = _mm256_min_epu32(m, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + j)));
  alignas(32) std::uint32_t lanes[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), m);
  std::uint32_t r = min_scalar(lanes, 8);
  for (; j < n; ++j) r = std::min(r, d[j]);
  return r;
}
#endif

using MinFn = std::uint32_t (*)(const std::uint32_t*, std::size_t);

MinFn pick_min() {
#if defined(__x86_64__)
  if (__builtin_cpu_supports("avx2")) return &min_avx2;
#endif
  return &min_scalar;
}

const MinFn g_min = pick_min();

Words random_strings(std::size_t n, std::size_t words, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Words w(n * words);
  for (auto& x : w) x = rng();
  return w;  // widths are multiples of 64 bits here, so there is no padding to clear
}

struct Best {
  std::vector<std::uint32_t> distance;
  std::vector<std::size_t> row;
};

// All distances, chunk by chunk; with `best`, also the nearest row of every query.
void run_kernel(const hm::Kernel& k, const Words& q, std::size_t nq, const Words& db, std::size_t n, std::size_t words,
                std::vector<std::uint32_t>& buf, Best* best) {
  if (best != nullptr) {
    best->distance.assign(nq, std::numeric_limits<std::uint32_t>::max());
    best->row.assign(nq, 0);
  }
  for (std::size_t j0 = 0; j0 < n; j0 += kChunkRows) {
    const std::size_t c = std::min(kChunkRows, n - j0);
    const std::uint64_t* rows = db.data() + j0 * words;
    if (nq == 1)
      k.one_to_many(q.data(), rows, c, words, words, buf.data());
    else
      k.many_to_many(q.data(), nq, words, rows, c, words, words, buf.data());
    if (best == nullptr) continue;
    for (std::size_t i = 0; i < nq; ++i) {
      const std::uint32_t* d = buf.data() + i * c;
      const std::uint32_t m = g_min(d, c);
      if (m < best->distance[i]) {  // first row with the new minimum
        best->distance[i] = m;
        best->row[i] = j0 + static_cast<std::size_t>(std::find(d, d + c, m) - d);
      }
    }
  }
}

cv::Mat as_mat(const Words& w, std::size_t first_row, std::size_t n, std::size_t words) {
  // Our words are little-endian 64-bit: byte b of a string is byte b of the row in OpenCV's layout.
  return cv::Mat(static_cast<int>(n), static_cast<int>(words * 8), CV_8U,
                 const_cast<std::uint64_t*>(w.data() + first_row * words), words * 8);
}

struct Row {
  std::string name;
  double distances = 0;  // pairs/s
  double best = 0;       // pairs/s
};

// The four outputs of Kernel::nearest for one image.
struct Mutual {
  std::vector<std::uint32_t> q_best = std::vector<std::uint32_t>(kImageQueries);
  std::vector<std::uint32_t> q_arg = std::vector<std::uint32_t>(kImageQueries);
  std::vector<std::uint32_t> r_best = std::vector<std::uint32_t>(kImageRows);
  std::vector<std::uint32_t> r_arg = std::vector<std::uint32_t>(kImageRows);

  bool operator==(const Mutual&) const = default;
};

// The cross-checked matches in `m`: query i and row q_arg[i] when that row's nearest query is i (and
// the query has a neighbour: with a limit, q_arg[i] may be UINT32_MAX).
std::vector<cv::DMatch> mutual_pairs(const Mutual& m) {
  std::vector<cv::DMatch> pairs;
  for (std::size_t i = 0; i < kImageQueries; ++i)
    if (m.q_arg[i] < kImageRows && m.r_arg[m.q_arg[i]] == i)
      pairs.emplace_back(static_cast<int>(i), static_cast<int>(m.q_arg[i]), static_cast<float>(m.q_best[i]));
  return pairs;
}

// The pairs of `pairs` with a distance <= limit.
std::vector<cv::DMatch> within(const std::vector<cv::DMatch>& pairs, std::uint32_t limit) {
  std::vector<cv::DMatch> w;
  for (const cv::DMatch& p : pairs)
    if (p.distance <= static_cast<float>(limit)) w.push_back(p);
  return w;
}

// `m` with the contract of Kernel::nearest's limit applied: minima above it become "no neighbour".
Mutual cut_at(Mutual m, std::uint32_t limit) {
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  for (std::size_t i = 0; i < m.q_best.size(); ++i)
    if (m.q_best[i] > limit) m.q_best[i] = m.q_arg[i] = kNone;
  for (std::size_t j = 0; j < m.r_best.size(); ++j)
    if (m.r_best[j] > limit) m.r_best[j] = m.r_arg[j] = kNone;
  return m;
}

// Random images of kImageRows rows with near duplicates of the queries planted (see the top of the file).
Words planted_images(const Words& q, std::size_t images, std::size_t words, std::uint32_t max_flips,
                     std::uint64_t seed) {
  Words db = random_strings(images * kImageRows, words, seed);
  std::mt19937_64 rng(seed + 1);
  std::vector<std::size_t> query(kImageQueries), row(kImageRows);
  for (std::size_t x = 0; x < kImageQueries; ++x) query[x] = x;
  for (std::size_t x = 0; x < kImageRows; ++x) row[x] = x;
  for (std::size_t m = 0; m < images; ++m) {
    std::shuffle(query.begin(), query.end(), rng);
    std::shuffle(row.begin(), row.end(), rng);
    for (std::size_t x = 0; x < kPlantedRows; ++x) {
      std::uint64_t* r = db.data() + (m * kImageRows + row[x]) * words;
      std::copy_n(q.data() + query[x] * words, words, r);
      const std::size_t flips = rng() % (max_flips + 1);
      for (std::size_t f = 0; f < flips; ++f) {
        const std::size_t bit = rng() % (64 * words);
        r[bit / 64] ^= std::uint64_t{1} << (bit % 64);
      }
    }
  }
  return db;
}

bool same_pairs(std::vector<cv::DMatch> a, std::vector<cv::DMatch> b) {
  const auto by_query = [](const cv::DMatch& x, const cv::DMatch& y) { return x.queryIdx < y.queryIdx; };
  std::sort(a.begin(), a.end(), by_query);
  std::sort(b.begin(), b.end(), by_query);
  return std::equal(a.begin(), a.end(), b.begin(), b.end(), [](const cv::DMatch& x, const cv::DMatch& y) {
    return x.queryIdx == y.queryIdx && x.trainIdx == y.trainIdx && x.distance == y.distance;
  });
}

// The nearest section (see the top of the file).
void bench_nearest(const Options& opt, const std::vector<const hm::Kernel*>& kernels) {
  std::printf(
      "\nnearest: %zu queries x %zu rows per call (one database image), %zu images, %zu rows per image near "
      "copies of queries; pairs/s = (queries x rows x images) / time;\nmatrix = many_to_many (whole matrix per "
      "image), blocked = nearest_by_blocks(many_to_many, portable fold), nearest = limit UINT32_MAX, limited = "
      "limit bits/10 - 2,\nratio(cv) = nearest / BFMatcher(NORM_HAMMING, crossCheck)::match\n\n",
      kImageQueries, kImageRows, opt.images, kPlantedRows);
  std::printf("%5s %5s  %-18s %12s %12s %12s %12s %14s %15s %9s\n", "bits", "limit", "kernel", "matrix/s", "blocked/s",
              "nearest/s", "limited/s", "nearest/matrix", "limited/nearest", "ratio(cv)");
  std::uint64_t seed = 1000;
  for (std::size_t bits : opt.bits) {
    const std::size_t words = vpr::words_for(bits);
    const auto limit = static_cast<std::uint32_t>(bits / 10 - 2);
    const Words q = random_strings(kImageQueries, words, seed++);
    const Words db = planted_images(q, opt.images, words, limit / 2, seed++);
    const double pairs = static_cast<double>(kImageQueries * kImageRows * opt.images);
    const auto image = [&](std::size_t m) { return db.data() + m * kImageRows * words; };
    const cv::Mat qmat = as_mat(q, 0, kImageQueries, words);

    cv::BFMatcher matcher(cv::NORM_HAMMING, true);
    std::vector<cv::DMatch> matches;
    const double cv_rate = pairs / time_best(opt.max_runs, [&] {
                             for (std::size_t m = 0; m < opt.images; ++m) {
                               matches.clear();
                               matcher.match(qmat, as_mat(db, m * kImageRows, kImageRows, words), matches);
                             }
                           });
    std::vector<std::vector<cv::DMatch>> cv_pairs;
    for (std::size_t m = 0; m < std::min(opt.images, kCheckedImages); ++m) {
      matches.clear();
      matcher.match(qmat, as_mat(db, m * kImageRows, kImageRows, words), matches);
      cv_pairs.push_back(matches);
    }

    std::vector<std::uint32_t> matrix(kImageQueries * kImageRows);
    Mutual out;
    const auto nearest = [&](const hm::Kernel& k, std::size_t m, Mutual& o, std::uint32_t lim) {
      k.nearest(q.data(), kImageQueries, words, image(m), kImageRows, words, words, o.q_best.data(), o.q_arg.data(),
                o.r_best.data(), o.r_arg.data(), lim);
    };
    const auto blocked = [&](const hm::Kernel& k, std::size_t m, Mutual& o) {
      hm::detail::nearest_by_blocks(k.many_to_many, &hm::detail::fold_distances, q.data(), kImageQueries, words,
                                    image(m), kImageRows, words, words, o.q_best.data(), o.q_arg.data(),
                                    o.r_best.data(), o.r_arg.data(), std::numeric_limits<std::uint32_t>::max());
    };
    constexpr std::uint32_t kUnlimited = std::numeric_limits<std::uint32_t>::max();
    for (const hm::Kernel* k : kernels) {
      const double matrix_rate =
          pairs / time_best(opt.max_runs, [&] {
            for (std::size_t m = 0; m < opt.images; ++m)
              k->many_to_many(q.data(), kImageQueries, words, image(m), kImageRows, words, words, matrix.data());
          });
      const double blocked_rate = pairs / time_best(opt.max_runs, [&] {
                                    for (std::size_t m = 0; m < opt.images; ++m) blocked(*k, m, out);
                                  });
      const double nearest_rate = pairs / time_best(opt.max_runs, [&] {
                                    for (std::size_t m = 0; m < opt.images; ++m) nearest(*k, m, out, kUnlimited);
                                  });
      const double limited_rate = pairs / time_best(opt.max_runs, [&] {
                                    for (std::size_t m = 0; m < opt.images; ++m) nearest(*k, m, out, limit);
                                  });

      for (std::size_t m = 0; m < cv_pairs.size(); ++m) {
        Mutual by_blocks, limited;
        nearest(*k, m, out, kUnlimited);
        blocked(*k, m, by_blocks);
        nearest(*k, m, limited, limit);
        const std::string where =
            std::string("kernel ") + k->name + ", " + std::to_string(bits) + " bits, image " + std::to_string(m) + ": ";
        if (!(out == by_blocks)) fail(where + "nearest and nearest_by_blocks differ");
        const std::vector<cv::DMatch> ours = mutual_pairs(out);
        if (!same_pairs(ours, cv_pairs[m]))
          fail(where + std::to_string(ours.size()) + " mutual pairs differ from OpenCV's " +
               std::to_string(cv_pairs[m].size()) + " cross-checked matches");
        if (!(limited == cut_at(out, limit)))
          fail(where + "nearest with limit " + std::to_string(limit) +
               " differs from the unlimited outputs cut at the limit");
        const std::vector<cv::DMatch> ours_within = mutual_pairs(limited);
        const std::vector<cv::DMatch> cv_within = within(cv_pairs[m], limit);
        if (!same_pairs(ours_within, cv_within))
          fail(where + std::to_string(ours_within.size()) + " mutual pairs within " + std::to_string(limit) +
               " differ from OpenCV's " + std::to_string(cv_within.size()));
        if (m == 0 && k == kernels.front())
          std::printf("(image 0: %zu cross-checked matches, %zu within the limit)\n", cv_pairs[m].size(),
                      cv_within.size());
      }
      std::printf("%5zu %5u  %-18s %10.3f G %10.3f G %10.3f G %10.3f G %13.2fx %14.2fx %8.1fx\n", bits, limit, k->name,
                  matrix_rate / 1e9, blocked_rate / 1e9, nearest_rate / 1e9, limited_rate / 1e9,
                  nearest_rate / matrix_rate, limited_rate / nearest_rate, nearest_rate / cv_rate);
    }
    std::printf("%5zu %5s  %-18s %12s %12s %10.3f G %12s %14s %15s %8.1fx\n", bits, "-", "opencv-crosscheck", "-", "-",
                cv_rate / 1e9, "-", "-", "-", 1.0);
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const Options opt = parse(argc, argv);
  cv::setNumThreads(1);

  std::printf("bench_hamming: %zu database rows, single thread, OpenCV %s (cv::setNumThreads(1))\n", opt.rows,
              CV_VERSION);
  std::printf("cpu features: %s; best kernel: %s\n", hm::cpu_features().c_str(), hm::best().name);
  std::printf(
      "pairs/s = (queries x rows) / %s of the fastest of up to %d runs; chunks of %zu rows; ratio = kernel / "
      "BFMatcher::match\n\n",
      g_wall ? "wall time" : "thread CPU time", opt.max_runs, kChunkRows);
  std::printf("%5s %7s  %-18s %12s %12s %9s %9s\n", "bits", "queries", "kernel", "distances/s", "bestmatch/s", "ratio",
              "ratio(bm)");

  std::vector<const hm::Kernel*> kernels;
  for (const hm::Kernel* k : hm::compiled()) {
    if (hm::supported(*k))
      kernels.push_back(k);
    else
      std::printf("(kernel %s not supported by this CPU: skipped)\n", k->name);
  }

  std::uint64_t seed = 1;
  for (std::size_t bits : opt.bits) {
    const std::size_t words = vpr::words_for(bits);
    const Words db = random_strings(opt.rows, words, seed++);

    std::vector<cv::Mat> train;
    for (std::size_t j0 = 0; j0 < opt.rows; j0 += kCvTrainRows)
      train.push_back(as_mat(db, j0, std::min(kCvTrainRows, opt.rows - j0), words));

    for (std::size_t nq : opt.queries) {
      const Words q = random_strings(nq, words, seed++);
      const double pairs = static_cast<double>(nq) * static_cast<double>(opt.rows);

      // OpenCV: BFMatcher::match computes every distance and keeps the nearest row per query.
      cv::BFMatcher matcher(cv::NORM_HAMMING);
      matcher.add(train);
      std::vector<cv::DMatch> matches;
      const cv::Mat qmat = as_mat(q, 0, nq, words);
      const double cv_s = time_best(opt.max_runs, [&] {
        matches.clear();  // knnMatch/match append to the vector they are given
        matcher.match(qmat, matches);
      });
      if (matches.size() != nq) fail("BFMatcher returned " + std::to_string(matches.size()) + " matches");
      const double cv_rate = pairs / cv_s;

      std::vector<Row> table;
      std::vector<std::uint32_t> buf(nq * kChunkRows);
      for (const hm::Kernel* k : kernels) {
        Row r;
        r.name = k->name;
        r.distances =
            pairs / time_best(opt.max_runs, [&] { run_kernel(*k, q, nq, db, opt.rows, words, buf, nullptr); });
        Best best;
        r.best = pairs / time_best(opt.max_runs, [&] { run_kernel(*k, q, nq, db, opt.rows, words, buf, &best); });
        table.push_back(r);

        // Same answers as OpenCV: the nearest distances, OpenCV's row numbering, and a sample of pairs.
        for (std::size_t i = 0; i < nq; ++i) {
          const cv::DMatch& m = matches[i];
          const std::size_t cv_row =
              static_cast<std::size_t>(m.imgIdx) * kCvTrainRows + static_cast<std::size_t>(m.trainIdx);
          const auto cv_dist = static_cast<std::uint32_t>(m.distance);
          const std::uint32_t at_cv_row = hm::naive_distance(q.data() + i * words, db.data() + cv_row * words, words);
          if (best.distance[i] != cv_dist || at_cv_row != cv_dist)
            fail(std::string("kernel ") + k->name + ", " + std::to_string(bits) + " bits, query " + std::to_string(i) +
                 ": nearest distance " + std::to_string(best.distance[i]) + " but OpenCV says " +
                 std::to_string(cv_dist) + " (row " + std::to_string(cv_row) + ", distance there " +
                 std::to_string(at_cv_row) + ")");
        }
        const std::size_t sample = std::min<std::size_t>(opt.rows, kChunkRows);
        k->many_to_many(q.data(), nq, words, db.data(), sample, words, words, buf.data());
        for (std::size_t i = 0; i < nq; ++i)
          for (std::size_t j = 0; j < sample; ++j) {
            const double ref = cv::norm(as_mat(q, i, 1, words), as_mat(db, j, 1, words), cv::NORM_HAMMING);
            if (static_cast<double>(buf[i * sample + j]) != ref)
              fail(std::string("kernel ") + k->name + ", " + std::to_string(bits) + " bits: distance(query " +
                   std::to_string(i) + ", row " + std::to_string(j) + ") = " + std::to_string(buf[i * sample + j]) +
                   " but cv::norm says " + std::to_string(ref));
          }
      }

      for (const Row& r : table)
        std::printf("%5zu %7zu  %-18s %10.3f G %10.3f G %8.1fx %8.1fx\n", bits, nq, r.name.c_str(), r.distances / 1e9,
                    r.best / 1e9, r.distances / cv_rate, r.best / cv_rate);
      std::printf("%5zu %7zu  %-18s %12s %10.3f G %9s %8.1fx\n", bits, nq, "opencv-bfmatcher", "-", cv_rate / 1e9, "-",
                  1.0);
      std::fflush(stdout);
    }
  }
  bench_nearest(opt, kernels);
  std::printf(
      "\nall kernels agree with OpenCV: BFMatcher's nearest distance of every query, cv::norm on the first "
      "%zu rows x all queries of every configuration, and BFMatcher's cross-checked matches of the first %zu "
      "images (all, and those within the limit with the limited nearest, whose outputs equal the unlimited "
      "ones cut at the limit)\n",
      std::min(opt.rows, kChunkRows), std::min(opt.images, kCheckedImages));
  return 0;
}

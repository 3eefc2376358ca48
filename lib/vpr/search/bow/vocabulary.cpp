// The vocabulary tree (vocabulary.hpp; formats/vocabulary.md).
//
// Training works level by level (breadth first): every node of a level that holds at least
// min_split descriptors (default k + 1; the root always) and two distinct ones is clustered by k-means (k-means++
// seeding from its own std::mt19937_64 seeded by the training seed and the node's index, then at most max_iterations
// rounds of assignment and bitwise-majority centres, stopping early when no assignment changes). The descriptors live
// in one buffer permuted so that every node's descriptors are one contiguous range; clustering a node reorders its
// range by child. A node of at most k descriptors stays a word: splitting it would give every training descriptor its
// own word (DBoW2 does so), words that only the training descriptors themselves fall into, which costs the vocabulary
// its recall on descriptors it was not trained on (docs/performance.md, bow). Nodes therefore come out in breadth-first
// order with contiguous children, which is the order of the binary file. Large nodes (the top levels) parallelise their
// seeding, assignments and bit counts over fixed chunks; the smaller nodes of a level are clustered
// in parallel, one per worker. All sums are integers and every chunk's result lands in a fixed slot,
// so the tree is the same for every thread count.
#include <vpr/search/bow/vocabulary.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cfloat>
#include <charconv>
#include <cmath>
#include <cstring>
#include <istream>
#include <limits>
#include <mutex>
#include <ostream>
#include <random>
#include <sstream>

#include <vpr/core/bits.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/payload.hpp>

namespace vpr::search::bow {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic{0x89, 'V', 'P', 'R', 'V', 'O', 'C', '\n'};
constexpr std::uint16_t kMajor = 2;
constexpr std::uint16_t kMinor = 0;
constexpr std::uint32_t kMaxChildren = 64;
constexpr std::uint32_t kMaxLevels = 10;
constexpr std::uint32_t kMaxLayoutBytes = 1U << 20;
constexpr std::size_t kChunk = 4096;        // rows per parallel chunk
constexpr std::size_t kBigNode = 1U << 15;  // nodes at least this large parallelise internally

// out[j] = metric distance between q and rows + j * stride, j < n.
void distances(const Metric& m, const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
               std::uint32_t* out, std::uint32_t* part) {
  const hamming::Kernel& k = m.kernel();
  if (m.plain()) {
    k.one_to_many(q, rows, n, stride, m.row_words(), out);
    return;
  }
  const auto& segs = m.segments();
  k.one_to_many(q, rows, n, stride, segs.front().words, out);
  for (std::size_t s = 1; s < segs.size(); ++s) {
    const Segment& g = segs[s];
    k.one_to_many(q + g.word, rows + g.word, n, stride, g.words, part);
    for (std::size_t j = 0; j < n; ++j) out[j] += g.weight * part[j];
  }
}

std::uint64_t node_seed(std::uint64_t seed, std::uint64_t node) {
  // splitmix64 of the pair: decorrelated streams per node, identical on every platform.
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (node + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

struct Trainer {
  const Metric& metric;
  std::size_t R;
  std::vector<std::uint64_t> rows;   // permuted copy, R words per row
  std::vector<std::uint32_t> image;  // image of every row (permuted alongside)
  const TrainOptions& opt;

  struct Child {
    std::vector<std::uint64_t> centre;
    std::size_t begin = 0, end = 0;
  };

  // Runs body(chunk, begin, end) over fixed chunks of [0, n).
  template <class F>
  void chunks(std::size_t n, unsigned threads, const F& body) const {
    const std::size_t nc = (n + kChunk - 1) / kChunk;
    parallel_for(nc, threads, [&](std::size_t c, unsigned) { body(c, c * kChunk, std::min(n, (c + 1) * kChunk)); });
  }

  // Nearest centre of every row of the range (ties to the lower centre); returns whether any changed.
  bool assign(const std::uint64_t* base, std::size_t n, const std::vector<std::uint64_t>& centres, std::size_t nc,
              std::vector<std::uint32_t>& a, unsigned threads) const {
    std::vector<std::uint8_t> changed((n + kChunk - 1) / kChunk, 0);
    chunks(n, threads, [&](std::size_t c, std::size_t b, std::size_t e) {
      std::vector<std::uint32_t> best(e - b, std::numeric_limits<std::uint32_t>::max()), d(e - b), part(e - b);
      std::vector<std::uint32_t> arg(e - b, 0);
      for (std::size_t j = 0; j < nc; ++j) {
        distances(metric, centres.data() + j * R, base + b * R, e - b, R, d.data(), part.data());
        for (std::size_t i = 0; i < e - b; ++i)
          if (d[i] < best[i]) {
            best[i] = d[i];
            arg[i] = static_cast<std::uint32_t>(j);
          }
      }
      bool ch = false;
      for (std::size_t i = 0; i < e - b; ++i)
        if (a[b + i] != arg[i]) {
          a[b + i] = arg[i];
          ch = true;
        }
      changed[c] = ch ? 1 : 0;
    });
    return std::any_of(changed.begin(), changed.end(), [](std::uint8_t v) { return v != 0; });
  }

  // Bitwise-majority centres of the clusters (an empty cluster keeps its centre); sizes[j] members.
  void majority(const std::uint64_t* base, std::size_t n, const std::vector<std::uint32_t>& a, std::size_t nc,
                std::vector<std::uint64_t>& centres, std::vector<std::size_t>& sizes, unsigned threads) const {
    const std::size_t bits = R * 64;
    const std::size_t nchunks = (n + kChunk - 1) / kChunk;
    std::vector<std::vector<std::uint32_t>> partial(nchunks);
    chunks(n, threads, [&](std::size_t c, std::size_t b, std::size_t e) {
      std::vector<std::uint32_t>& counts = partial[c];
      counts.assign(nc * (bits + 1), 0);  // per cluster: bits counts, then the member count
      std::vector<std::uint64_t> acc(nc * R * 8, 0);
      std::vector<std::uint32_t> pending(nc, 0);
      const auto flush = [&](std::size_t j) {
        spread_flush(acc.data() + j * R * 8, R, counts.data() + j * (bits + 1));
        pending[j] = 0;
      };
      for (std::size_t i = b; i < e; ++i) {
        const std::size_t j = a[i];
        spread_add(base + i * R, R, acc.data() + j * R * 8);
        ++counts[j * (bits + 1) + bits];
        if (++pending[j] == kSpreadMaxAdds) flush(j);
      }
      for (std::size_t j = 0; j < nc; ++j)
        if (pending[j] > 0) flush(j);
    });
    std::vector<std::uint32_t> total(nc * (bits + 1), 0);
    for (const auto& p : partial)
      for (std::size_t x = 0; x < total.size(); ++x) total[x] += p[x];
    sizes.assign(nc, 0);
    for (std::size_t j = 0; j < nc; ++j) {
      const std::uint32_t* ct = total.data() + j * (bits + 1);
      const std::uint64_t members = ct[bits];
      sizes[j] = members;
      if (members == 0) continue;
      std::uint64_t* c = centres.data() + j * R;
      for (std::size_t w = 0; w < R; ++w) {
        std::uint64_t word = 0;
        for (std::size_t t = 0; t < 64; ++t)
          if (2 * std::uint64_t{ct[w * 64 + t]} > members) word |= std::uint64_t{1} << t;
        c[w] = word;
      }
    }
  }

  // Clusters rows [begin, end); returns the non-empty clusters (empty when the range cannot be split:
  // fewer than two distinct descriptors). Reorders the range by cluster.
  std::vector<Child> cluster(std::size_t begin, std::size_t end, std::uint64_t seed, unsigned threads) {
    const std::size_t n = end - begin;
    if (n < 2) return {};
    std::uint64_t* base = rows.data() + begin * R;
    std::mt19937_64 rng(seed);
    const std::size_t k = opt.k;
    std::vector<std::uint64_t> centres;
    centres.reserve(k * R);
    // k-means++: the first centre uniformly, then each next with probability proportional to the
    // squared distance to the nearest centre chosen so far.
    std::size_t pick = static_cast<std::size_t>(rng() % n);
    centres.insert(centres.end(), base + pick * R, base + (pick + 1) * R);
    std::vector<std::uint32_t> dmin(n);
    chunks(n, threads, [&](std::size_t, std::size_t b, std::size_t e) {
      std::vector<std::uint32_t> part(e - b);
      distances(metric, centres.data(), base + b * R, e - b, R, dmin.data() + b, part.data());
    });
    const std::size_t nchunks = (n + kChunk - 1) / kChunk;
    std::vector<std::uint64_t> sums(nchunks);
    while (centres.size() / R < k) {
      chunks(n, threads, [&](std::size_t c, std::size_t b, std::size_t e) {
        std::uint64_t s = 0;
        for (std::size_t i = b; i < e; ++i) s += std::uint64_t{dmin[i]} * dmin[i];
        sums[c] = s;
      });
      std::uint64_t total = 0;
      for (std::uint64_t s : sums) total += s;
      if (total == 0) break;  // every row equals a centre
      std::uint64_t r = rng() % total;
      std::size_t c = 0;
      while (r >= sums[c]) r -= sums[c++];
      std::size_t i = c * kChunk;
      for (;; ++i) {
        const std::uint64_t d2 = std::uint64_t{dmin[i]} * dmin[i];
        if (r < d2) break;
        r -= d2;
      }
      const std::size_t at = centres.size();
      centres.insert(centres.end(), base + i * R, base + (i + 1) * R);
      chunks(n, threads, [&](std::size_t, std::size_t b, std::size_t e) {
        std::vector<std::uint32_t> d(e - b), part(e - b);
        distances(metric, centres.data() + at, base + b * R, e - b, R, d.data(), part.data());
        for (std::size_t x = b; x < e; ++x) dmin[x] = std::min(dmin[x], d[x - b]);
      });
    }
    const std::size_t nc = centres.size() / R;
    if (nc < 2) return {};
    std::vector<std::uint32_t> a(n, 0);
    assign(base, n, centres, nc, a, threads);
    std::vector<std::size_t> sizes;
    for (std::uint32_t it = 0; it < opt.max_iterations; ++it) {
      majority(base, n, a, nc, centres, sizes, threads);
      if (!assign(base, n, centres, nc, a, threads)) break;
    }
    // Reorder the range by cluster (stable).
    std::vector<std::size_t> start(nc + 1, 0);
    for (std::uint32_t j : a) ++start[j + 1];
    for (std::size_t j = 0; j < nc; ++j) start[j + 1] += start[j];
    std::vector<std::uint64_t> tmp(n * R);
    std::vector<std::uint32_t> timg(n);
    {
      std::vector<std::size_t> next(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t to = next[a[i]]++;
        std::copy_n(base + i * R, R, tmp.data() + to * R);
        timg[to] = image[begin + i];
      }
    }
    std::copy(tmp.begin(), tmp.end(), base);
    std::copy(timg.begin(), timg.end(), image.begin() + static_cast<std::ptrdiff_t>(begin));
    std::vector<Child> out;
    for (std::size_t j = 0; j < nc; ++j) {
      if (start[j + 1] == start[j]) continue;
      Child ch;
      ch.centre.assign(centres.begin() + static_cast<std::ptrdiff_t>(j * R),
                       centres.begin() + static_cast<std::ptrdiff_t>((j + 1) * R));
      ch.begin = begin + start[j];
      ch.end = begin + start[j + 1];
      out.push_back(std::move(ch));
    }
    return out;
  }
};

[[noreturn]] void text_fail(const std::string& name, std::size_t line, const std::string& msg) {
  throw FormatError(name + ":" + std::to_string(line) + ": " + msg);
}

}  // namespace

std::string name(Weighting w) {
  switch (w) {
    case Weighting::tfidf:
      return "tfidf";
    case Weighting::tf:
      return "tf";
    case Weighting::idf:
      return "idf";
    case Weighting::binary:
      return "binary";
  }
  return "?";
}

std::string name(Scoring s) {
  switch (s) {
    case Scoring::l1:
      return "l1";
    case Scoring::l2:
      return "l2";
    case Scoring::chi2:
      return "chi2";
    case Scoring::kl:
      return "kl";
    case Scoring::bhattacharyya:
      return "bhattacharyya";
    case Scoring::dot:
      return "dot";
  }
  return "?";
}

Weighting parse_weighting(const std::string& text) {
  for (std::uint8_t i = 0; i <= 3; ++i)
    if (name(static_cast<Weighting>(i)) == text) return static_cast<Weighting>(i);
  throw UsageError("unknown weighting '" + text + "' (known: tfidf, tf, idf, binary)");
}

Scoring parse_scoring(const std::string& text) {
  for (std::uint8_t i = 0; i <= 5; ++i)
    if (name(static_cast<Scoring>(i)) == text) return static_cast<Scoring>(i);
  throw UsageError("unknown scoring '" + text + "' (known: l1, l2, chi2, kl, bhattacharyya, dot)");
}

double kl_log_epsilon() { return std::log(DBL_EPSILON); }

void normalize(BowVector& v, Scoring s) {
  if (s == Scoring::dot) return;
  double norm = 0;
  if (s == Scoring::l2) {
    for (const auto& e : v) norm += e.second * e.second;
    norm = std::sqrt(norm);
  } else {
    for (const auto& e : v) norm += std::fabs(e.second);
  }
  if (norm > 0)
    for (auto& e : v) e.second /= norm;
}

double score(Scoring s, const BowVector& v, const BowVector& w) {
  double acc = 0;
  std::size_t i = 0, j = 0;
  const double leps = kl_log_epsilon();
  double kl_const = 0;
  if (s == Scoring::kl)
    for (const auto& e : v) kl_const += e.second * (std::log(e.second) - leps);
  while (i < v.size() && j < w.size()) {
    if (v[i].first < w[j].first) {
      ++i;
    } else if (w[j].first < v[i].first) {
      ++j;
    } else {
      const double a = v[i].second, b = w[j].second;
      switch (s) {
        case Scoring::l1:
          acc += std::fabs(a) + std::fabs(b) - std::fabs(a - b);
          break;
        case Scoring::l2:
        case Scoring::dot:
          acc += a * b;
          break;
        case Scoring::chi2:
          acc += a * b / (a + b);
          break;
        case Scoring::kl:
          acc += a * (leps - std::log(b));
          break;
        case Scoring::bhattacharyya:
          acc += std::sqrt(a * b);
          break;
      }
      ++i;
      ++j;
    }
  }
  switch (s) {
    case Scoring::l1:
      return acc / 2;
    case Scoring::l2:
      return acc >= 1 ? 1.0 : 1.0 - std::sqrt(1.0 - acc);
    case Scoring::chi2:
      return 2 * acc;
    case Scoring::kl:
      return std::exp(-(kl_const + acc));
    case Scoring::bhattacharyya:
    case Scoring::dot:
      return acc;
  }
  return acc;
}

Vocabulary Vocabulary::train(const Metric& metric, const std::string& layout, const std::uint64_t* rows, std::size_t n,
                             const std::vector<std::uint64_t>& offsets, const TrainOptions& opt) {
  if (opt.k < 2 || opt.k > kMaxChildren)
    throw UsageError("vocabulary: k must be in [2, 64], got " + std::to_string(opt.k));
  if (opt.levels < 1 || opt.levels > kMaxLevels)
    throw UsageError("vocabulary: levels must be in [1, 10], got " + std::to_string(opt.levels));
  if (offsets.empty() || offsets.front() != 0 || offsets.back() != n)
    throw UsageError("vocabulary: image offsets do not cover the rows");
  if (n == 0) throw UsageError("vocabulary: no descriptors to train on");
  const std::size_t R = metric.row_words();
  Trainer t{metric, R, std::vector<std::uint64_t>(rows, rows + n * R), std::vector<std::uint32_t>(n), opt};
  std::size_t images = 0;
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    if (offsets[i + 1] > offsets[i]) ++images;
    for (std::uint64_t r = offsets[i]; r < offsets[i + 1]; ++r) t.image[r] = static_cast<std::uint32_t>(i);
  }

  Vocabulary v;
  v.k_ = opt.k;
  v.levels_ = opt.levels;
  v.weighting_ = opt.weighting;
  v.scoring_ = opt.scoring;
  v.row_words_ = R;
  v.layout_ = layout;
  v.trained_on_ = n;
  std::vector<std::pair<std::size_t, std::size_t>> range{{0, n}};
  v.parent_.push_back(kNone);
  v.first_.push_back(0);
  v.count_.push_back(0);
  v.desc_.assign(R, 0);

  const std::uint64_t total = std::uint64_t{n} * opt.levels;
  std::atomic<std::uint64_t> done{0};
  std::mutex progress_mutex;
  const auto report = [&](std::uint64_t add) {
    const std::uint64_t now = done.fetch_add(add) + add;
    if (opt.progress) {
      std::lock_guard lock(progress_mutex);
      opt.progress(now, total);
    }
  };

  const std::size_t min_split = std::max<std::size_t>(2, opt.min_split == 0 ? std::size_t{opt.k} + 1 : opt.min_split);
  std::vector<std::uint32_t> level{0};  // the root is always clustered (if it has two distinct rows)
  for (std::uint32_t depth = 0; depth < opt.levels && !level.empty(); ++depth) {
    std::vector<std::vector<Trainer::Child>> result(level.size());
    std::vector<std::size_t> small;
    for (std::size_t x = 0; x < level.size(); ++x) {
      const auto [b, e] = range[level[x]];
      if (e - b >= kBigNode && opt.threads > 1) {
        result[x] = t.cluster(b, e, node_seed(opt.seed, level[x]), opt.threads);
        report(e - b);
      } else {
        small.push_back(x);
      }
    }
    parallel_for(small.size(), opt.threads, [&](std::size_t s, unsigned) {
      const std::size_t x = small[s];
      const auto [b, e] = range[level[x]];
      result[x] = t.cluster(b, e, node_seed(opt.seed, level[x]), 1);
      report(e - b);
    });
    std::vector<std::uint32_t> next;
    for (std::size_t x = 0; x < level.size(); ++x) {
      const std::uint32_t node = level[x];
      if (result[x].empty()) continue;
      v.first_[node] = static_cast<std::uint32_t>(v.parent_.size());
      v.count_[node] = static_cast<std::uint32_t>(result[x].size());
      for (Trainer::Child& ch : result[x]) {
        const auto id = static_cast<std::uint32_t>(v.parent_.size());
        v.parent_.push_back(node);
        v.first_.push_back(0);
        v.count_.push_back(0);
        v.desc_.insert(v.desc_.end(), ch.centre.begin(), ch.centre.end());
        range.emplace_back(ch.begin, ch.end);
        if (ch.end - ch.begin >= min_split) next.push_back(id);
      }
    }
    level = std::move(next);
  }
  if (opt.progress) opt.progress(total, total);

  // idf of every leaf over the training images.
  v.weight_.assign(v.parent_.size(), 0.0);
  std::vector<std::uint64_t> stamp(offsets.size(), 0);
  std::uint64_t clock = 0;
  for (std::size_t node = 0; node < v.parent_.size(); ++node) {
    if (v.count_[node] != 0) continue;
    ++clock;
    std::size_t ni = 0;
    for (std::size_t r = range[node].first; r < range[node].second; ++r)
      if (stamp[t.image[r]] != clock) {
        stamp[t.image[r]] = clock;
        ++ni;
      }
    v.weight_[node] = ni > 0 ? std::log(static_cast<double>(images) / static_cast<double>(ni)) : 0.0;
  }
  v.finish();
  return v;
}

void Vocabulary::finish() {
  const std::size_t m = parent_.size();
  depth_.assign(m, 0);
  word_.assign(m, kNone);
  word_node_.clear();
  for (std::size_t i = 1; i < m; ++i) depth_[i] = static_cast<std::uint8_t>(depth_[parent_[i]] + 1);
  for (std::size_t i = 0; i < m; ++i)
    if (count_[i] == 0) {
      word_[i] = static_cast<std::uint32_t>(word_node_.size());
      word_node_.push_back(static_cast<std::uint32_t>(i));
    }
}

std::uint32_t Vocabulary::word(const Metric& metric, const std::uint64_t* row, std::uint32_t level,
                               std::uint32_t* at_level) const {
  std::uint32_t node = 0;
  std::uint32_t at = 0;
  std::array<std::uint32_t, kMaxChildren> d{}, part{};
  while (count_[node] != 0) {
    const std::uint32_t f = first_[node], c = count_[node];
    distances(metric, row, desc_.data() + std::size_t{f} * row_words_, c, row_words_, d.data(), part.data());
    std::uint32_t best = 0;
    for (std::uint32_t j = 1; j < c; ++j)
      if (d[j] < d[best]) best = j;
    node = f + best;
    if (depth_[node] <= level) at = node;
  }
  if (at_level != nullptr) *at_level = at;
  return word_[node];
}

void Vocabulary::transform(const Metric& metric, const std::uint64_t* rows, std::size_t n, Weighting weighting,
                           Scoring scoring, BowVector& out, std::vector<std::uint32_t>* words_out, std::uint32_t level,
                           std::vector<std::uint32_t>* nodes) const {
  out.clear();
  std::vector<std::uint32_t> local;
  std::vector<std::uint32_t>& words = words_out != nullptr ? *words_out : local;
  words.resize(n);
  if (nodes != nullptr) nodes->resize(n);
  for (std::size_t i = 0; i < n; ++i)
    words[i] = word(metric, rows + i * row_words_, level, nodes != nullptr ? nodes->data() + i : nullptr);
  if (n == 0) return;
  std::vector<std::uint32_t> sorted(words);
  std::sort(sorted.begin(), sorted.end());
  const double inv_n = 1.0 / static_cast<double>(n);
  for (std::size_t i = 0; i < sorted.size();) {
    std::size_t j = i;
    while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
    const double occurrences = static_cast<double>(j - i);
    const double idf = word_weight(sorted[i]);
    double w = 0;
    switch (weighting) {
      case Weighting::tfidf:
        w = occurrences * idf * inv_n;
        break;
      case Weighting::tf:
        w = occurrences * inv_n;
        break;
      case Weighting::idf:
        w = idf;
        break;
      case Weighting::binary:
        w = 1;
        break;
    }
    if (w > 0) out.emplace_back(sorted[i], w);
    i = j;
  }
  normalize(out, scoring);
}

void Vocabulary::check_layout(const Metric& metric, const std::string& layout, const std::string& what) const {
  if (layout_ != layout || row_words_ != metric.row_words())
    throw FormatError(what + ": the vocabulary was built for descriptor layout '" + layout_ + "' (" +
                      std::to_string(row_words_) + " words per row), the index's layout is '" + layout + "' (" +
                      std::to_string(metric.row_words()) + " words per row)");
  std::vector<std::uint64_t> valid(row_words_, 0);
  for (const Segment& g : metric.segments())
    for (std::uint32_t b = 0; b < g.bits; ++b) valid[g.word + b / 64] |= std::uint64_t{1} << (b % 64);
  for (std::size_t i = 0; i < parent_.size(); ++i)
    for (std::size_t w = 0; w < row_words_; ++w)
      if ((desc_[i * row_words_ + w] & ~valid[w]) != 0)
        throw FormatError(what + ": vocabulary node " + std::to_string(i) + " has padding bits set");
}

bool Vocabulary::same_tree(const Vocabulary& other) const {
  Vocabulary a = other;
  a.trained_on_ = trained_on_;
  return a == *this;
}

std::uint64_t Vocabulary::memory_bytes() const {
  return parent_.capacity() * 4 + first_.capacity() * 4 + count_.capacity() * 4 + weight_.capacity() * 8 +
         desc_.capacity() * 8 + depth_.capacity() + word_.capacity() * 4 + word_node_.capacity() * 4 +
         layout_.capacity();
}

// ---- binary format (formats/vocabulary.md sec. 2) ----

void Vocabulary::write(PayloadWriter& out) const {
  out.write(kMagic.data(), kMagic.size());
  out.put(kMajor);
  out.put(kMinor);
  out.put(k_);
  out.put(levels_);
  out.put(static_cast<std::uint8_t>(weighting_));
  out.put(static_cast<std::uint8_t>(scoring_));
  out.put(std::uint16_t{0});
  out.put(static_cast<std::uint32_t>(row_words_));
  out.put(static_cast<std::uint32_t>(layout_.size()));
  out.write(layout_.data(), layout_.size());
  out.put(trained_on_);
  out.put(static_cast<std::uint64_t>(parent_.size()));
  out.write(parent_.data(), parent_.size() * 4);
  out.write(count_.data(), count_.size() * 4);
  out.write(weight_.data(), weight_.size() * 8);
  out.write(desc_.data(), desc_.size() * 8);
}

Vocabulary Vocabulary::read(PayloadReader& in) {
  const std::string what = "vocabulary";
  std::array<std::uint8_t, 8> magic{};
  in.read(magic.data(), magic.size(), what + " magic");
  if (magic != kMagic) in.fail("not a vocabulary (wrong magic bytes)");
  const auto major = in.get<std::uint16_t>(what + " version");
  const auto minor = in.get<std::uint16_t>(what + " version");
  if (major > kMajor)
    throw VersionError(in.name() + ": vocabulary format version " + std::to_string(major) + "." +
                       std::to_string(minor) + " is newer than this program reads (" + std::to_string(kMajor) + "." +
                       std::to_string(kMinor) + "); upgrade vpr-cues");
  if (major < 1)
    in.fail("vocabulary format version " + std::to_string(major) + "." + std::to_string(minor) + " does not exist");
  Vocabulary v;
  v.k_ = in.get<std::uint32_t>(what + " header");
  v.levels_ = in.get<std::uint32_t>(what + " header");
  const auto weighting = in.get<std::uint8_t>(what + " header");
  const auto scoring = in.get<std::uint8_t>(what + " header");
  const auto reserved = in.get<std::uint16_t>(what + " header");
  const auto R = in.get<std::uint32_t>(what + " header");
  const auto length = in.get<std::uint32_t>(what + " header");
  if (v.k_ < 2 || v.k_ > kMaxChildren) in.fail("vocabulary: k " + std::to_string(v.k_) + " is not in [2, 64]");
  if (v.levels_ < 1 || v.levels_ > kMaxLevels)
    in.fail("vocabulary: levels " + std::to_string(v.levels_) + " is not in [1, 10]");
  if (weighting > 3) in.fail("vocabulary: weighting " + std::to_string(weighting) + " is not in [0, 3]");
  if (scoring > 5) in.fail("vocabulary: scoring " + std::to_string(scoring) + " is not in [0, 5]");
  if (reserved != 0) in.fail("vocabulary: reserved field is " + std::to_string(reserved) + ", not 0");
  if (R == 0 || R > 1024) in.fail("vocabulary: row words " + std::to_string(R) + " is not in [1, 1024]");
  if (length > kMaxLayoutBytes) in.fail("vocabulary: layout length " + std::to_string(length) + " exceeds 1 MiB");
  v.weighting_ = static_cast<Weighting>(weighting);
  v.scoring_ = static_cast<Scoring>(scoring);
  v.row_words_ = R;
  v.layout_ = in.get_string(length, what + " layout");
  if (major >= 2) v.trained_on_ = in.get<std::uint64_t>(what + " trained-on count");
  const auto m = in.get<std::uint64_t>(what + " node count");
  if (m == 0 || m > std::numeric_limits<std::uint32_t>::max() - 1)
    in.fail("vocabulary: node count " + std::to_string(m) + " is not in [1, 2^32 - 2]");
  in.get_vector(v.parent_, m, what + " parents");
  in.get_vector(v.count_, m, what + " child counts");
  in.get_vector(v.weight_, m, what + " weights");
  in.get_vector(v.desc_, m * R, what + " descriptors");
  // Structure: breadth-first order, children of a node contiguous, parents non-decreasing.
  if (v.parent_[0] != kNone) in.fail("vocabulary: node 0 (the root) has parent " + std::to_string(v.parent_[0]));
  v.first_.assign(m, 0);
  std::vector<std::uint32_t> seen(m, 0);
  std::vector<std::uint8_t> depth(m, 0);
  for (std::uint64_t i = 1; i < m; ++i) {
    const std::uint32_t p = v.parent_[i];
    if (p >= i)
      in.fail("vocabulary: node " + std::to_string(i) + ": parent " + std::to_string(p) + " does not precede it");
    if (i > 1 && p < v.parent_[i - 1])
      in.fail("vocabulary: node " + std::to_string(i) + ": parent " + std::to_string(p) +
              " is before the previous node's (" + std::to_string(v.parent_[i - 1]) +
              "); nodes must be in breadth-first order");
    if (seen[p] == 0) v.first_[p] = static_cast<std::uint32_t>(i);
    ++seen[p];
    depth[i] = static_cast<std::uint8_t>(depth[p] + 1);
    if (depth[i] > v.levels_)
      in.fail("vocabulary: node " + std::to_string(i) + " is at depth " + std::to_string(depth[i]) +
              ", deeper than levels " + std::to_string(v.levels_));
  }
  std::vector<std::uint64_t> valid(R, ~std::uint64_t{0});
  for (std::uint64_t i = 0; i < m; ++i) {
    if (seen[i] != v.count_[i])
      in.fail("vocabulary: node " + std::to_string(i) + " declares " + std::to_string(v.count_[i]) + " children, " +
              std::to_string(seen[i]) + " nodes name it as parent");
    if (v.count_[i] > v.k_)
      in.fail("vocabulary: node " + std::to_string(i) + " has " + std::to_string(v.count_[i]) +
              " children, more than k " + std::to_string(v.k_));
    if (!std::isfinite(v.weight_[i]) || v.weight_[i] < 0)
      in.fail("vocabulary: node " + std::to_string(i) + " has weight " + std::to_string(v.weight_[i]) +
              " (must be finite and >= 0)");
  }
  for (std::size_t w = 0; w < R; ++w)
    if (v.desc_[w] != 0) in.fail("vocabulary: the root's descriptor is not zero");
  v.finish();
  return v;
}

void Vocabulary::save(const std::string& path) const {
  io::ByteSink sink(path);
  PayloadWriter out(sink);
  write(out);
  const std::uint32_t crc = out.crc();
  sink.write(&crc, sizeof crc);
  sink.commit();
}

Vocabulary Vocabulary::load(const std::string& path, const Metric& metric, const std::string& layout) {
  io::ByteSource source(path);
  const auto head = source.peek(kMagic.size());
  if (head.size() >= 1 && head[0] == kMagic[0]) {
    PayloadReader in(source);
    Vocabulary v = read(in);
    const std::uint32_t crc = in.crc();
    std::uint32_t recorded = 0;
    source.read_exact(&recorded, sizeof recorded, "vocabulary CRC");
    if (recorded != crc) throw FormatError(source.name() + ": vocabulary CRC-32 mismatch (the file is corrupt)");
    std::uint8_t extra = 0;
    if (source.read(&extra, 1) != 0) throw FormatError(source.name() + ": bytes after the vocabulary's CRC");
    v.check_layout(metric, layout, source.name());
    return v;
  }
  return read_text(source, metric, layout);
}

// ---- ORB-SLAM's text format (formats/vocabulary.md sec. 3) ----

Vocabulary Vocabulary::read_text(io::ByteSource& source, const Metric& metric, const std::string& layout) {
  const std::string& name = source.name();
  io::LineReader in(source);
  std::string line;
  std::size_t lineno = 1;
  if (!in.next(line)) text_fail(name, 1, "empty file: expected the header 'k L scoring weighting'");
  const auto fields = [](const std::string& s) {
    std::vector<std::string_view> out;
    std::size_t i = 0;
    while (i < s.size()) {
      while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
      const std::size_t b = i;
      while (i < s.size() && s[i] != ' ' && s[i] != '\t' && s[i] != '\r') ++i;
      if (i > b) out.emplace_back(s.data() + b, i - b);
    }
    return out;
  };
  const auto integer = [&](std::string_view f, long long lo, long long hi, const char* what) {
    const auto v = parse_number<long long>(f);
    if (!v || *v < lo || *v > hi)
      text_fail(name, lineno,
                std::string(what) + " '" + printable(f) + "' is not an integer in [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
    return *v;
  };
  auto h = fields(line);
  if (h.size() != 4)
    text_fail(name, 1, "header has " + std::to_string(h.size()) + " fields, expected 'k L scoring weighting'");
  Vocabulary v;
  v.k_ = static_cast<std::uint32_t>(integer(h[0], 2, kMaxChildren, "k"));
  v.levels_ = static_cast<std::uint32_t>(integer(h[1], 1, kMaxLevels, "L"));
  v.scoring_ = static_cast<Scoring>(integer(h[2], 0, 5, "scoring"));
  v.weighting_ = static_cast<Weighting>(integer(h[3], 0, 3, "weighting"));

  // Nodes as the file numbers them (0 = root, line n + 1 = node n).
  std::vector<std::uint32_t> parent{kNone};
  std::vector<std::uint8_t> leaf{0}, depth{0};
  std::vector<std::size_t> line_of{1};
  std::vector<double> weight{0.0};
  std::vector<std::uint8_t> bytes;  // descriptor bytes, `width` per node
  std::vector<std::vector<std::uint32_t>> children(1);
  std::size_t width = 0;
  while (in.next(line)) {
    lineno = in.line_number();
    auto f = fields(line);
    if (f.empty()) continue;
    if (f.size() < 4)
      text_fail(name, lineno,
                "expected 'parent is_leaf <descriptor bytes> weight', got " + std::to_string(f.size()) + " fields");
    if (width == 0) {
      width = f.size() - 3;
      bytes.assign(width, 0);  // the root's
    } else if (f.size() - 3 != width) {
      text_fail(
          name, lineno,
          "node has " + std::to_string(f.size() - 3) + " descriptor bytes, earlier nodes " + std::to_string(width));
    }
    const auto id = static_cast<std::uint32_t>(parent.size());
    const auto p = static_cast<std::uint32_t>(integer(f[0], 0, static_cast<long long>(id) - 1, "parent"));
    if (leaf[p] != 0)
      text_fail(name, lineno, "parent " + std::to_string(p) + " (line " + std::to_string(line_of[p]) + ") is a leaf");
    const auto is_leaf = static_cast<std::uint8_t>(integer(f[1], 0, 1, "is_leaf"));
    for (std::size_t b = 0; b < width; ++b)
      bytes.push_back(static_cast<std::uint8_t>(integer(f[2 + b], 0, 255, "descriptor byte")));
    const std::string_view wf = f.back();
    const auto parsed = parse_number<double>(wf);
    if (!parsed || *parsed < 0) text_fail(name, lineno, "weight '" + printable(wf) + "' is not a finite number >= 0");
    const double w = *parsed;
    const auto d = static_cast<std::uint8_t>(depth[p] + 1);
    if (d > v.levels_)
      text_fail(name, lineno, "node at depth " + std::to_string(d) + ", deeper than L " + std::to_string(v.levels_));
    children[p].push_back(id);
    if (children[p].size() > v.k_)
      text_fail(name, lineno, "parent " + std::to_string(p) + " has more than k " + std::to_string(v.k_) + " children");
    parent.push_back(p);
    leaf.push_back(is_leaf);
    depth.push_back(d);
    line_of.push_back(lineno);
    weight.push_back(w);
    children.emplace_back();
  }
  if (parent.size() == 1) text_fail(name, lineno, "no nodes after the header");
  for (std::size_t i = 0; i < parent.size(); ++i)
    if (leaf[i] == 0 && children[i].empty())
      text_fail(
          name, line_of[i],
          i == 0 ? "the root has no children" : "node " + std::to_string(i) + " is not a leaf but has no children");

  const std::size_t bits = width * 8;
  if (!metric.plain() || metric.segments().front().bits != bits)
    throw FormatError(name + ": the text vocabulary holds " + std::to_string(bits) + "-bit descriptors (" +
                      std::to_string(width) + " bytes per node), the index's layout '" + layout + "' has " +
                      std::to_string(metric.segments().front().bits) + "-bit descriptors" +
                      (metric.plain() ? "" : " and weighted cues"));
  v.row_words_ = metric.row_words();
  v.layout_ = layout;
  // Breadth-first renumbering (children keep their file order).
  std::vector<std::uint32_t> order{0};
  for (std::size_t q = 0; q < order.size(); ++q)
    for (std::uint32_t c : children[order[q]]) order.push_back(c);
  const std::size_t m = order.size();
  std::vector<std::uint32_t> renum(m);
  for (std::size_t i = 0; i < m; ++i) renum[order[i]] = static_cast<std::uint32_t>(i);
  v.parent_.resize(m);
  v.first_.assign(m, 0);
  v.count_.assign(m, 0);
  v.weight_.resize(m);
  v.desc_.assign(m * v.row_words_, 0);
  for (std::size_t i = 0; i < m; ++i) {
    const std::uint32_t o = order[i];
    v.parent_[i] = o == 0 ? kNone : renum[parent[o]];
    v.count_[i] = static_cast<std::uint32_t>(children[o].size());
    v.first_[i] = children[o].empty() ? 0 : renum[children[o].front()];
    v.weight_[i] = weight[o];
    std::memcpy(v.desc_.data() + i * v.row_words_, bytes.data() + std::size_t{o} * width, width);
  }
  v.finish();
  return v;
}

void Vocabulary::write_text(std::ostream& out, const Metric& metric) const {
  if (!metric.plain() || metric.row_words() != row_words_ || metric.segments().front().bits % 8 != 0)
    throw UsageError("the ORB-SLAM text format holds whole-byte descriptors without weighted cues; layout '" + layout_ +
                     "' does not fit it");
  const std::size_t bytes = metric.segments().front().bits / 8;
  out << k_ << ' ' << levels_ << ' ' << static_cast<int>(scoring_) << ' ' << static_cast<int>(weighting_) << '\n';
  char buf[32];
  for (std::size_t i = 1; i < parent_.size(); ++i) {
    out << parent_[i] << ' ' << (count_[i] == 0 ? 1 : 0);
    const auto* b = reinterpret_cast<const std::uint8_t*>(desc_.data() + i * row_words_);
    for (std::size_t j = 0; j < bytes; ++j) out << ' ' << static_cast<unsigned>(b[j]);
    const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, weight_[i]);
    out << ' ' << std::string_view(buf, static_cast<std::size_t>(p - buf)) << '\n';
  }
}

}  // namespace vpr::search::bow

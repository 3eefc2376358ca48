// Exact brute force (formats/index.md sec. 4.1). The paper's BF score: a query descriptor counts
// for a database image when it and some descriptor of that image are each other's nearest neighbour
// (OpenCV's BFMatcher crossCheck: ties go to the lowest index in both directions) and their distance
// is within the threshold; score = count / #query descriptors. "nearest" drops the cross-check.
#include <vpr/search/bf/bf.hpp>

#include <algorithm>
#include <limits>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/search/payload.hpp>

namespace vpr::search::bf {

namespace {

// Per-worker buffers of one query.
struct Scratch {
  std::vector<std::uint32_t> q_best, q_arg, r_best, r_arg, dist, tmp;
};

// q_best/q_arg and r_best/r_arg from the nq x nr distance matrix in s.dist, ties to the lowest index
// (the rule of the kernels' nearest()).
void nearest_from_matrix(Scratch& s, std::size_t nq, std::size_t nr) {
  constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
  std::fill(s.r_best.begin(), s.r_best.end(), kNone);
  std::fill(s.r_arg.begin(), s.r_arg.end(), kNone);
  for (std::size_t i = 0; i < nq; ++i) {
    const std::uint32_t* d = s.dist.data() + i * nr;
    std::uint32_t best = kNone, arg = kNone;
    for (std::size_t j = 0; j < nr; ++j) {
      if (d[j] < best) {
        best = d[j];
        arg = static_cast<std::uint32_t>(j);
      }
      if (d[j] < s.r_best[j]) {
        s.r_best[j] = d[j];
        s.r_arg[j] = static_cast<std::uint32_t>(i);
      }
    }
    s.q_best[i] = best;
    s.q_arg[i] = arg;
  }
}

class BruteForce final : public Index {
 public:
  explicit BruteForce(const Header& layout) : Index("bf", layout), rows_(metric().row_words() * 64) {}

  nlohmann::json params() const override { return nlohmann::json::object(); }

  std::vector<Hit> query(const ImageRecord& query, const QueryOptions& options) const override {
    const bool mutual = resolve_score(options.score) == "mutual";
    const BitMatrix q = metric().pack(query);
    const std::size_t nq = q.rows();
    const std::size_t images = std::min(options.limit, this->images().size());
    if (nq == 0 || images == 0) return {};

    // One set of buffers per worker; counts[p] is written by the worker that took image p only.
    const unsigned threads = std::max(1U, std::min<unsigned>(options.threads, static_cast<unsigned>(images)));
    std::vector<Scratch> scratch(threads);
    std::vector<std::uint32_t> counts(images, 0);
    const std::size_t stride = rows_.stride_words();
    const Metric& m = metric();

    parallel_for(images, threads, [&](std::size_t p, unsigned worker) {
      const std::size_t first = offsets_[p];
      const std::size_t nr = offsets_[p + 1] - first;
      if (nr == 0) return;
      Scratch& s = scratch[worker];
      s.q_best.resize(nq);
      s.q_arg.resize(nq);
      s.r_best.resize(nr);
      s.r_arg.resize(nr);
      if (m.plain()) {
        // Limited to the threshold: a query counts only if q_best <= threshold, and then its nearest
        // row's r_best <= threshold too, so those minima (and r_arg) are those of the unlimited
        // search; the kernel may skip pairs it can prove to be farther.
        m.kernel().nearest(q.data(), nq, stride, rows_.row(first), nr, stride, m.row_words(), s.q_best.data(),
                           s.q_arg.data(), s.r_best.data(), s.r_arg.data(), options.threshold);
      } else {
        s.dist.resize(nq * nr);
        m.many_to_many(q.data(), nq, stride, rows_.row(first), nr, stride, s.dist.data(), s.tmp);
        nearest_from_matrix(s, nq, nr);
      }
      std::uint32_t count = 0;
      for (std::size_t i = 0; i < nq; ++i)
        if (s.q_best[i] <= options.threshold && (!mutual || s.r_arg[s.q_arg[i]] == i)) ++count;
      counts[p] = count;
    });

    std::vector<Hit> hits;
    for (std::size_t p = 0; p < images; ++p)
      if (counts[p] > 0)
        hits.push_back(
            {static_cast<std::uint32_t>(p), static_cast<double>(counts[p]) / static_cast<double>(nq), counts[p]});
    return hits;
  }

  std::uint64_t memory_bytes() const override {
    return rows_.rows() * rows_.stride_words() * sizeof(std::uint64_t) + offsets_.size() * sizeof(std::uint64_t);
  }

  nlohmann::json stats() const override {
    return {{"rows", rows_.rows()}, {"row_words", rows_.stride_words()}, {"kernel", metric().kernel().name}};
  }

  void save_payload(PayloadWriter& out) const override {
    out.put(static_cast<std::uint64_t>(rows_.rows()));
    out.put(static_cast<std::uint32_t>(rows_.stride_words()));
    out.put_rows(rows_);
  }

  void load_payload(PayloadReader& in) override {
    const auto rows = in.get<std::uint64_t>("bf payload");
    const auto words = in.get<std::uint32_t>("bf payload");
    if (words != metric().row_words())
      in.fail("bf payload: rows of " + std::to_string(words) + " words, the layout needs " +
              std::to_string(metric().row_words()));
    if (rows != descriptors())
      in.fail("bf payload: " + std::to_string(rows) + " rows, the image table has " + std::to_string(descriptors()) +
              " descriptors");
    rows_.clear();
    in.get_rows(rows_, rows, "bf payload rows");
    check_padding(in);
    offsets_.assign(1, 0);
    for (const ImageInfo& image : images()) offsets_.push_back(offsets_.back() + image.descriptors);
  }

 protected:
  void add_rows(std::uint32_t, const BitMatrix& rows) override {
    const std::size_t at = rows_.rows();
    rows_.resize(at + rows.rows());
    std::copy_n(rows.data(), rows.rows() * rows.stride_words(), rows_.row(at));
    offsets_.push_back(rows_.rows());
  }

 private:
  // Every padding bit of every segment must be zero (formats/index.md sec. 4), else distances lie.
  void check_padding(const PayloadReader& in) const {
    for (const Segment& seg : metric().segments()) {
      if (seg.bits % 64 == 0) continue;
      const std::uint64_t mask = ~((std::uint64_t{1} << (seg.bits % 64)) - 1);
      const std::size_t w = seg.word + seg.words - 1;
      for (std::size_t r = 0; r < rows_.rows(); ++r)
        if ((rows_.row(r)[w] & mask) != 0) in.fail("bf payload: row " + std::to_string(r) + " has padding bits set");
    }
  }

  BitMatrix rows_;
  std::vector<std::uint64_t> offsets_{0};  // image p's rows are [offsets_[p], offsets_[p + 1])
};

}  // namespace

Method method() {
  return {"bf",
          "exact brute force: every query descriptor against every database descriptor (mutual = "
          "cross-checked nearest neighbours)",
          {},
          {"mutual", "nearest"},
          [](const nlohmann::json&, const Header& layout) -> std::unique_ptr<Index> {
            return std::make_unique<BruteForce>(layout);
          }};
}

}  // namespace vpr::search::bf

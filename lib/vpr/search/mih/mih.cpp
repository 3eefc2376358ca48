// Multi-index hashing (formats/index.md sec. 4.5; docs/vpr-index.md explains why it is exact).
//
// The descriptor string of every stored row (segment 0 of the metric's rows: the descriptor with its
// append-mode cue copies) is cut into M disjoint substrings of at most 64 bits, substring i with a
// hash table (search/buckets.hpp) from its value to the ids of the rows that have it. A query with
// threshold T gives substring i the radius r_i (sum of r_i + 1 = T + 1): if a row is within T of the
// query, some substring differs in at most r_i bits (else the distance would be at least T + 1), so
// probing, in every table, each value within r_i bits of the query's substring finds every such row.
// Weighted-mode cues only add to the distance (d + W * d_cue >= d), so the descriptor part bounds it
// from below and the same candidates suffice. Candidates are deduplicated (a bitset over the rows)
// and verified with the full metric: the result is exactly the set of pairs within T, from which
// the scores follow as bf's (mutual: the cross-checked nearest neighbour with ties to the lowest
// index in both directions; nearest). When the probes would outnumber the rows (T near D/2) or pass 2^20, every
// row is a candidate instead: the same answer at the cost of brute force.
//
// `substrings=auto` picks M from the descriptor length and the database size, and picks again (and
// rebuilds the tables) whenever the database has doubled since; otherwise adding appends to the
// tables. Queries split their descriptors over options.threads workers.
#include <vpr/search/mih/mih.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/search/buckets.hpp>
#include <vpr/search/payload.hpp>

namespace vpr::search::mih {

namespace {

constexpr std::uint32_t kAuto = 0;

// Bits [first, first + bits) of a packed row (bits <= 64, within the descriptor segment).
std::uint64_t substring_of(const std::uint64_t* row, std::uint32_t first, std::uint32_t bits) {
  const std::uint32_t w = first / 64, o = first % 64;
  std::uint64_t v = row[w] >> o;
  if (o != 0 && o + bits > 64) v |= row[w + 1] << (64 - o);
  return bits == 64 ? v : v & ((std::uint64_t{1} << bits) - 1);
}

// Calls f(key ^ mask) for every mask of at most `left` bits among bits [from, bits), each once.
template <class F>
void within(std::uint64_t key, std::uint32_t from, std::uint32_t bits, int left, F& f) {
  f(key);
  if (left <= 0) return;
  for (std::uint32_t b = from; b < bits; ++b) within(key ^ (std::uint64_t{1} << b), b + 1, bits, left - 1, f);
}

// sum over k <= r of C(n, k), in double (a cost estimate).
double ball(std::uint32_t n, int r) {
  double term = 1, sum = 1;
  for (int k = 1; k <= r; ++k) {
    term = term * static_cast<double>(n - static_cast<std::uint32_t>(k) + 1) / k;
    sum += term;
  }
  return r < 0 ? 0 : sum;
}

// One pair within the threshold: database row, distance, query descriptor; `best` = the query
// descriptor is the row's nearest among the query's (lowest index on ties).
struct Pair {
  std::uint32_t row = 0, dist = 0, query = 0;
  bool best = false;
};

struct Probe {
  std::uint32_t table = 0;
  std::uint64_t key = 0;
};

// Per-worker buffers of one query.
struct Scratch {
  std::vector<std::uint64_t> seen;        // per database row: already a candidate of this query descriptor
  std::vector<Probe> probes;              // of one query descriptor
  std::vector<Bucket> buckets;            // their non-empty buckets
  std::vector<std::uint32_t> candidates;  // new row ids
  std::vector<Pair> pairs;
};

// The substring count the parameter asks for: kAuto, or M within [ceil(bits / 64), bits] (substrings
// of 1 to 64 bits; a count outside is taken to the nearest end).
std::uint32_t substrings_of(const nlohmann::json& param, std::uint32_t bits) {
  if (param.is_string()) return kAuto;  // "auto", the one word the parameter takes
  const auto m = param.get<std::int64_t>();
  return static_cast<std::uint32_t>(std::clamp<std::int64_t>(m, std::max(1U, (bits + 63) / 64), bits));
}

class MultiIndex final : public Index {
 public:
  MultiIndex(const Header& layout, nlohmann::json substrings)
      : Index("mih", layout), param_(std::move(substrings)), bits_(metric().segments().front().bits) {
    fixed_ = substrings_of(param_, bits_);
    rows_.stride = metric().row_words();
    set_widths(substring_widths(bits_, fixed_ == kAuto ? auto_substrings(bits_, 0) : fixed_));
  }

  nlohmann::json params() const override { return {{"substrings", param_}}; }
  std::vector<std::string> scores() const override { return {"mutual", "nearest"}; }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;

  std::uint64_t memory_bytes() const override {
    std::uint64_t bytes = rows_.memory_bytes();
    for (const auto& t : tables_) bytes += t.memory_bytes();
    return bytes;
  }

  // vpr-inspect: M, the widths, the radii at the paper's threshold (floor(0.1 x bits) - 1), per table
  // the non-empty buckets and the largest bucket, the largest of all.
  nlohmann::json stats() const override {
    std::vector<std::uint64_t> buckets, largest;
    for (const auto& t : tables_) {
      const auto c = t.counts();
      buckets.push_back(c.buckets);
      largest.push_back(c.largest);
    }
    const std::uint32_t t0 = threshold_from_ratio(0.1, metric().max_distance());
    return {{"substrings", widths_.size()},
            {"widths", widths_},
            {"radii", {{"threshold", t0}, {"radius", substring_radii(widths_, t0)}}},
            {"picked_for_rows", picked_for_},
            {"rows", rows_.rows()},
            {"buckets", buckets},
            {"largest_buckets", largest},
            {"largest_bucket", largest.empty() ? 0 : *std::max_element(largest.begin(), largest.end())},
            {"kernel", metric().kernel().name}};
  }

  void save_payload(PayloadWriter& out) const override {
    out.put(static_cast<std::uint32_t>(metric().row_words()));
    out.put(static_cast<std::uint32_t>(widths_.size()));
    for (std::uint32_t w : widths_) out.put(w);
    out.put(picked_for_);
    rows_.save(out);
  }

  void load_payload(PayloadReader& in) override;

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override {
    const std::size_t base = rows_.rows();
    const std::vector<std::uint32_t> widths = widths_;
    const std::uint64_t picked = picked_for_;
    rows_.append(image, rows, "mih");
    const std::size_t end = rows_.rows();
    try {
      if (fixed_ == kAuto && end > base && end >= 2 * picked_for_) {
        picked_for_ = end;
        const auto m = auto_substrings(bits_, picked_for_);
        if (m != widths_.size()) {
          set_widths(substring_widths(bits_, m));
          insert_rows(0, end);
          return;
        }
      }
      insert_rows(base, end);
    } catch (...) {  // out of memory: leave the index as it was (Index::add drops the image)
      picked_for_ = picked;
      rows_.truncate(image);
      if (widths != widths_) {
        set_widths(widths);
        insert_rows(0, base);  // may throw again: the index is then unusable either way
      } else {
        for (auto& t : tables_) t.drop_from(static_cast<std::uint32_t>(base));
      }
      throw;
    }
  }

 private:
  void set_widths(const std::vector<std::uint32_t>& widths) {
    widths_ = widths;
    first_.clear();
    tables_.clear();
    std::uint32_t first = 0;
    for (std::uint32_t w : widths_) {
      first_.push_back(first);
      first += w;
      tables_.emplace_back(w);
    }
  }

  void insert_rows(std::size_t from, std::size_t to) {
    for (std::size_t t = 0; t < tables_.size(); ++t) {
      for (std::size_t r = from; r < to; ++r)
        tables_[t].insert(substring_of(rows_.row(r), first_[t], widths_[t]), static_cast<std::uint32_t>(r), "mih");
      tables_[t].maybe_compact();
    }
  }

  // The pairs within the threshold of query descriptor i (row `qrow`), rows below id_limit.
  void pairs_of(const std::uint64_t* qrow, std::uint32_t i, const std::vector<int>& radii, bool scan,
                std::uint64_t id_limit, std::uint32_t threshold, Scratch& s) const;

  nlohmann::json param_;          // the parameter: "auto" or a number
  std::uint32_t bits_;            // descriptor bits (segment 0)
  std::uint32_t fixed_ = kAuto;   // M, or kAuto
  std::uint64_t picked_for_ = 0;  // auto: the row count M was last picked for
  std::vector<std::uint32_t> widths_, first_;
  std::vector<BucketMap<std::uint64_t>> tables_;
  Rows rows_;
};

void MultiIndex::pairs_of(const std::uint64_t* qrow, std::uint32_t i, const std::vector<int>& radii, bool scan,
                          std::uint64_t id_limit, std::uint32_t threshold, Scratch& s) const {
  const Metric& m = metric();
  const auto verify = [&](std::uint32_t id) {
    const std::uint32_t d = m.distance(qrow, rows_.row(id));
    if (d <= threshold) s.pairs.push_back({id, d, i, false});
  };
  if (scan) {
    for (std::uint64_t id = 0; id < id_limit; ++id) verify(static_cast<std::uint32_t>(id));
    return;
  }
  // In stages, so that the random accesses of one stage overlap (memory latency is the cost): (1)
  // every probe key of every table, its filter word prefetched; (2) the filter-positive ones, their
  // home slots prefetched; (3) their buckets, prefetched; (4) the new ids among them (a bitset over the
  // rows), rows prefetched a few candidates ahead of (5) the exact distances.
  s.probes.clear();
  for (std::size_t t = 0; t < tables_.size(); ++t) {
    if (radii[t] < 0) continue;
    const BucketMap<std::uint64_t>& table = tables_[t];
    auto add = [&](std::uint64_t key) {
      __builtin_prefetch(table.filter.data() + (table.filter_bit(key) >> 6));
      s.probes.push_back({static_cast<std::uint32_t>(t), key});
    };
    within(substring_of(qrow, first_[t], widths_[t]), 0, widths_[t], radii[t], add);
  }
  std::size_t kept = 0;
  for (const Probe& p : s.probes) {
    const BucketMap<std::uint64_t>& table = tables_[p.table];
    if (!table.maybe_has(p.key)) continue;
    __builtin_prefetch(table.slots.data() + table.home(p.key));
    s.probes[kept++] = p;
  }
  s.buckets.clear();
  for (std::size_t k = 0; k < kept; ++k) {
    const BucketMap<std::uint64_t>& table = tables_[s.probes[k].table];
    const auto* slot = table.find(s.probes[k].key);
    if (slot == nullptr || slot->size == 0) continue;
    const std::uint32_t* ids = table.pool.data() + slot->start;
    __builtin_prefetch(ids);
    s.buckets.push_back({ids, slot->size});
  }
  std::uint64_t* seen = s.seen.data();
  s.candidates.clear();
  collect_new(s.buckets, id_limit, seen, s.candidates);
  constexpr std::size_t kAhead = 16;
  const std::size_t nc = s.candidates.size();
  for (std::size_t j = 0; j < std::min(nc, kAhead); ++j) __builtin_prefetch(rows_.row(s.candidates[j]));
  for (std::size_t j = 0; j < nc; ++j) {
    if (j + kAhead < nc) __builtin_prefetch(rows_.row(s.candidates[j + kAhead]));
    const std::uint32_t id = s.candidates[j];
    verify(id);
    seen[id >> 6] &= ~(std::uint64_t{1} << (id & 63U));
  }
}

std::vector<Hit> MultiIndex::query(const ImageRecord& q, const QueryOptions& options) const {
  const bool mutual = resolve_score(options.score) == "mutual";
  const BitMatrix rows = metric().pack(q);
  const std::size_t nq = rows.rows();
  const std::size_t limit = std::min(options.limit, images().size());
  if (nq == 0 || limit == 0) return {};
  const std::uint64_t id_limit = rows_.offsets[limit];
  if (id_limit == 0) return {};

  const std::vector<int> radii = substring_radii(widths_, options.threshold);
  double probes = 0;
  for (std::size_t t = 0; t < widths_.size(); ++t) probes += ball(widths_[t], radii[t]);
  // Scan when the probes of a query descriptor would outnumber the rows, or pass 2^20 (which bounds
  // its probe list to 16 MiB).
  const bool scan = probes >= static_cast<double>(id_limit) || probes > 1048576.0;

  // Workers take blocks of query descriptors; each collects its pairs.
  constexpr std::size_t kBlock = 16;
  const std::size_t blocks = (nq + kBlock - 1) / kBlock;
  const unsigned threads = std::max(1U, std::min<unsigned>(options.threads, static_cast<unsigned>(blocks)));
  std::vector<Scratch> scratch(threads);
  if (!scan)
    for (Scratch& s : scratch) s.seen.assign((id_limit + 63) / 64, 0);
  parallel_for(blocks, threads, [&](std::size_t b, unsigned worker) {
    for (std::size_t i = b * kBlock; i < std::min(nq, (b + 1) * kBlock); ++i)
      pairs_of(rows.row(i), static_cast<std::uint32_t>(i), radii, scan, id_limit, options.threshold, scratch[worker]);
  });
  std::vector<Pair> pairs = std::move(scratch.front().pairs);
  for (std::size_t w = 1; w < scratch.size(); ++w)
    pairs.insert(pairs.end(), scratch[w].pairs.begin(), scratch[w].pairs.end());

  // A row's nearest query descriptor within the threshold: the lowest distance, then the lowest index.
  if (mutual) {
    std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) {
      return a.row != b.row ? a.row < b.row : a.dist != b.dist ? a.dist < b.dist : a.query < b.query;
    });
    for (std::size_t k = 0; k < pairs.size(); ++k) pairs[k].best = k == 0 || pairs[k - 1].row != pairs[k].row;
  }
  // A query descriptor's nearest row in each image: the lowest distance, then the lowest row.
  std::sort(pairs.begin(), pairs.end(),
            [](const Pair& a, const Pair& b) { return a.query != b.query ? a.query < b.query : a.row < b.row; });
  std::vector<std::uint32_t> counts(limit, 0);
  for (std::size_t k = 0; k < pairs.size();) {
    const std::uint32_t image = rows_.image_of[pairs[k].row];
    std::size_t nearest = k;
    std::size_t e = k + 1;
    for (; e < pairs.size() && pairs[e].query == pairs[k].query && rows_.image_of[pairs[e].row] == image; ++e)
      if (pairs[e].dist < pairs[nearest].dist) nearest = e;
    if (!mutual || pairs[nearest].best) ++counts[image];
    k = e;
  }
  std::vector<Hit> hits;
  for (std::size_t p = 0; p < limit; ++p)
    if (counts[p] > 0)
      hits.push_back(
          {static_cast<std::uint32_t>(p), static_cast<double>(counts[p]) / static_cast<double>(nq), counts[p]});
  return hits;
}

void MultiIndex::load_payload(PayloadReader& in) {
  const std::string what = "mih payload";
  const auto r = in.get<std::uint32_t>(what);
  if (r != metric().row_words())
    in.fail(what + ": row words " + std::to_string(r) + ", the layout needs " + std::to_string(metric().row_words()));
  const auto m = in.get<std::uint32_t>(what);
  if (m == 0 || m > bits_)
    in.fail(what + ": " + std::to_string(m) + " substrings of " + std::to_string(bits_) + " descriptor bits");
  if (fixed_ != kAuto && m != fixed_)
    in.fail(what + ": " + std::to_string(m) + " substrings, the parameters say " + std::to_string(fixed_));
  std::vector<std::uint32_t> widths;
  std::uint64_t sum = 0;
  for (std::uint32_t t = 0; t < m; ++t) {
    const auto w = in.get<std::uint32_t>(what + " substring widths");
    if (w == 0 || w > 64) in.fail(what + ": substring " + std::to_string(t) + " of " + std::to_string(w) + " bits");
    widths.push_back(w);
    sum += w;
  }
  if (sum != bits_)
    in.fail(what + ": substrings of " + std::to_string(sum) + " bits in all, the descriptor has " +
            std::to_string(bits_));
  const auto picked = in.get<std::uint64_t>(what);
  const auto count = in.get<std::uint64_t>(what);
  if (count != descriptors())
    in.fail(what + ": " + std::to_string(count) + " rows, the image table has " + std::to_string(descriptors()) +
            " descriptors");
  if (count > std::numeric_limits<std::uint32_t>::max()) in.fail(what + ": more than 2^32 - 1 rows");
  if (picked > count)
    in.fail(what + ": substrings picked for " + std::to_string(picked) + " of " + std::to_string(count) + " rows");
  if (fixed_ != kAuto && picked != 0)
    in.fail(what + ": a fixed substring count picked for " + std::to_string(picked) + " rows");
  Rows loaded;
  loaded.load(in, metric(), count, images(), what);

  // The tables are rebuilt from the rows (ids in row order, as incremental adds made them).
  rows_ = std::move(loaded);
  picked_for_ = picked;
  set_widths(widths);
  insert_rows(0, rows_.rows());
}

}  // namespace

std::uint32_t auto_substrings(std::uint32_t bits, std::uint64_t rows) {
  // Norouzi's rule is substrings of about log2(N) bits, so that a bucket of random codes holds about
  // one row. Real descriptors' substrings have far less entropy (correlated, unbalanced bits, many
  // similar descriptors), and buckets grow: on the real-derived ORB data of tests/bench (bench_mih,
  // docs/performance.md) 3 bits more than log2(N) was fastest (M = 12 of 256 bits at 454,000 rows;
  // M = 10, 14, 18 and 24 were slower). At least 16 bits, at most 64.
  const double log2n = std::log2(static_cast<double>(std::max<std::uint64_t>(rows, 2)));
  const double width = std::clamp(std::round(log2n) + 3.0, 16.0, 64.0);
  const auto m = static_cast<std::uint32_t>(std::lround(static_cast<double>(bits) / width));
  return std::clamp(m, std::max(1U, (bits + 63) / 64), bits);
}

std::vector<std::uint32_t> substring_widths(std::uint32_t bits, std::uint32_t m) {
  std::vector<std::uint32_t> w(m, bits / m);
  for (std::uint32_t i = 0; i < bits % m; ++i) ++w[i];
  return w;
}

std::vector<int> substring_radii(const std::vector<std::uint32_t>& widths, std::uint32_t threshold) {
  const std::uint64_t budget = std::uint64_t{threshold} + 1, m = widths.size();
  std::vector<int> radii(widths.size());
  for (std::size_t i = 0; i < widths.size(); ++i) {
    const std::uint64_t units = budget / m + (i < budget % m ? 1 : 0);
    radii[i] = static_cast<int>(std::min<std::uint64_t>(units, std::uint64_t{widths[i]} + 1)) - 1;
  }
  return radii;
}

Method method() {
  Method m;
  m.name = "mih";
  m.summary =
      "multi-index hashing (Norouzi et al. 2012): substring hash tables probed within radii that cannot miss a "
      "pair within the threshold, candidates verified; exact, the answer of bf (scores: mutual, nearest)";
  m.params = {
      {"substrings",
       Param::Type::integer,
       0,
       1,
       65536,
       false,
       "auto (from the descriptor length and the database size, picked again when the database has doubled) or "
       "the number M of substrings (taken into [ceil(D / 64), D] for D descriptor bits)",
       {"auto"},
       "auto"},
  };
  m.create = [](const nlohmann::json& params, const Header& layout) -> std::unique_ptr<Index> {
    return std::make_unique<MultiIndex>(layout, params.at("substrings"));
  };
  return m;
}

}  // namespace vpr::search::mih

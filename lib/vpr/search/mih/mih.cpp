// Multi-index hashing (formats/index.md sec. 4.5; docs/vpr-index.md explains why it is exact).
//
// The descriptor string of every stored row (segment 0 of the metric's rows: the descriptor with its
// append-mode cue copies) is cut into M disjoint substrings of at most 64 bits, substring i with a
// table from its value to the ids of the rows that have it. A query with threshold T gives substring
// i the radius r_i (sum of r_i + 1 = T + 1): if a row is within T of the query, some substring
// differs in at most r_i bits (else the distance would be at least T + 1), so probing, in every
// table, each value within r_i bits of the query's substring finds every such row. Weighted-mode
// cues only add to the distance (d + W * d_cue >= d), so the descriptor part bounds it from below and
// the same candidates suffice. Candidates are deduplicated (a bitset over the rows) and verified with
// the full metric: the result is exactly the set of pairs within T, from which the scores follow as
// bf's (mutual: the cross-checked nearest neighbour with ties to the lowest index in both
// directions; nearest). When the probes would outnumber the rows (T near D/2) or pass 2^20, every
// row is a candidate instead: the same answer at the cost of brute force.
//
// Bit order: the pigeonhole argument holds for any partition of the bits, so the substrings need not
// be runs of consecutive bits. Real descriptors' bits are unbalanced and correlated, and a run of
// consecutive ORB bits makes a few huge buckets; the index learns a bit order from a sample of the
// stored rows (greedy: bits by decreasing variance, each into the substring whose bits it is least
// correlated with), and substring i is the run i of the descriptor string permuted by that order.
//
// Tables: built at once by counting sort (train()), per table a directory over the high bits of the
// substring value (offsets into the entries), the entries (a row id with the value's low bits above
// it in one u32 when they fit, else the id and the low bits apart), sorted by value then id, and an
// occupancy filter; about 5 bytes per row and table. Rows
// added after the last build are "pending": a query compares them by brute force (the batched kernel,
// as bf), and train() rebuilds the tables when the pending rows pass 1/8 of the built ones, so the
// incremental protocol pays at most about 1/8 of bf's time for them. The bit order (and with `auto`
// the substring count) is learned again at a rebuild when the rows have doubled since it was last
// learned.
#include <vpr/search/mih/mih.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/search/buckets.hpp>
#include <vpr/search/payload.hpp>

namespace vpr::search::mih {

namespace {

constexpr std::uint32_t kAuto = 0;
constexpr std::size_t kSample = 4096;     // rows a bit order is learned from (evenly spaced)
constexpr std::size_t kPendingShare = 8;  // train() rebuilds when pending rows pass built / 8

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

std::vector<std::uint32_t> identity_order(std::uint32_t bits) {
  std::vector<std::uint32_t> order(bits);
  for (std::uint32_t j = 0; j < bits; ++j) order[j] = j;
  return order;
}

// The substring values of a row under a bit order: substring t is bits order[first_t ..
// first_t + w_t) of the descriptor string, bit j of its value the string's bit order[first_t + j].
// Per substring, one table entry per descriptor byte it draws on and byte value (the value bits that
// byte sets), so a value costs at most w_t lookups in a table of a few KiB; the identity order reads
// the bits directly.
class SubstringKeys {
 public:
  void set(const std::vector<std::uint32_t>& order, const std::vector<std::uint32_t>& widths,
           const std::vector<std::uint32_t>& first) {
    identity_ = order == identity_order(static_cast<std::uint32_t>(order.size()));
    order_ = order;
    widths_ = widths;
    first_ = first;
    parts_.clear();
    begin_.assign(1, 0);
    lut_.clear();
    for (std::size_t t = 0; t < widths.size() && !identity_; ++t) {
      const std::size_t from = parts_.size();
      for (std::uint32_t j = 0; j < widths[t]; ++j) {
        const std::uint32_t in = order[first[t] + j], byte = in / 8, bit = in % 8;
        std::size_t k = from;
        while (k < parts_.size() && parts_[k].byte != byte) ++k;
        if (k == parts_.size()) {
          parts_.push_back({byte, static_cast<std::uint32_t>(lut_.size())});
          lut_.resize(lut_.size() + 256, 0);
        }
        for (std::uint32_t v = 0; v < 256; ++v)
          if (((v >> bit) & 1U) != 0) lut_[parts_[k].base + v] |= std::uint64_t{1} << j;
      }
      begin_.push_back(static_cast<std::uint32_t>(parts_.size()));
    }
  }
  bool identity() const { return identity_; }
  std::uint64_t key(const std::uint64_t* row, std::size_t t) const {
    if (identity_) return substring_of(row, first_[t], widths_[t]);
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(row);
    std::uint64_t k = 0;
    for (std::uint32_t p = begin_[t]; p < begin_[t + 1]; ++p) k |= lut_[parts_[p].base + bytes[parts_[p].byte]];
    return k;
  }
  // The same value bit by bit: for a query descriptor, whose few values are not worth bringing
  // the tables (tens of KiB per substring) into the cache.
  std::uint64_t key_by_bits(const std::uint64_t* row, std::size_t t) const {
    if (identity_) return substring_of(row, first_[t], widths_[t]);
    std::uint64_t k = 0;
    for (std::uint32_t j = 0; j < widths_[t]; ++j) {
      const std::uint32_t b = order_[first_[t] + j];
      k |= ((row[b / 64] >> (b % 64)) & 1U) << j;
    }
    return k;
  }
  std::uint64_t memory_bytes() const {
    return lut_.capacity() * sizeof(std::uint64_t) + parts_.capacity() * sizeof(Part) +
           order_.capacity() * sizeof(std::uint32_t);
  }

 private:
  struct Part {
    std::uint32_t byte = 0, base = 0;
  };
  bool identity_ = true;
  std::vector<std::uint32_t> order_, widths_, first_, begin_;
  std::vector<Part> parts_;
  std::vector<std::uint64_t> lut_;
};

// A bit order for substrings of these widths, learned from up to kSample rows of `rows` (evenly
// spaced among the first n): bits by decreasing variance p(1 - p), each into the substring (with
// room left) whose bits so far it is least correlated with (sum of squared correlations over the
// sample; ties to the emptier, then the first), so every substring gets high-variance bits early and
// weakly dependent bits throughout: its values spread over more buckets.
std::vector<std::uint32_t> learn_order(const Rows& rows, std::size_t n, std::uint32_t bits,
                                       const std::vector<std::uint32_t>& widths) {
  const std::size_t s = std::min(n, kSample);
  if (s < 64 || widths.size() < 2) return identity_order(bits);
  const std::size_t sw = (s + 63) / 64;
  std::vector<std::uint64_t> col(std::size_t{bits} * sw, 0);  // bit j of sample i: col[j * sw + i / 64]
  for (std::size_t i = 0; i < s; ++i) {
    const std::uint64_t* r = rows.row(i * n / s);
    for (std::uint32_t j = 0; j < bits; ++j)
      if (((r[j / 64] >> (j % 64)) & 1U) != 0) col[j * sw + i / 64] |= std::uint64_t{1} << (i % 64);
  }
  const auto ones = [&](std::size_t j, std::size_t k) {
    std::uint64_t c = 0;
    for (std::size_t w = 0; w < sw; ++w)
      c += static_cast<std::uint64_t>(std::popcount(col[j * sw + w] & col[k * sw + w]));
    return static_cast<double>(c) / static_cast<double>(s);
  };
  std::vector<double> p(bits), var(bits);
  for (std::uint32_t j = 0; j < bits; ++j) {
    p[j] = ones(j, j);
    var[j] = p[j] * (1 - p[j]);
  }
  std::vector<std::uint32_t> by_var = identity_order(bits);
  std::stable_sort(by_var.begin(), by_var.end(), [&](std::uint32_t a, std::uint32_t b) { return var[a] > var[b]; });
  std::vector<std::vector<std::uint32_t>> members(widths.size());
  for (std::uint32_t j : by_var) {
    std::size_t pick = widths.size();
    double pick_cost = 0;
    for (std::size_t t = 0; t < widths.size(); ++t) {
      if (members[t].size() >= widths[t]) continue;
      double cost = 0;
      if (var[j] > 0)
        for (std::uint32_t k : members[t]) {
          if (var[k] <= 0) continue;
          const double cov = ones(j, k) - p[j] * p[k];
          cost += cov * cov / (var[j] * var[k]);
        }
      if (pick == widths.size() || cost < pick_cost ||
          (cost == pick_cost && members[t].size() < members[pick].size())) {
        pick = t;
        pick_cost = cost;
      }
    }
    members[pick].push_back(j);
  }
  std::vector<std::uint32_t> order;
  for (auto& m : members) order.insert(order.end(), m.begin(), m.end());
  return order;
}

// One pair within the threshold: database row, distance, query descriptor; `best` = the query
// descriptor is the row's nearest among the query's (lowest index on ties).
struct Pair {
  std::uint32_t row = 0, dist = 0, query = 0;
  bool best = false;
};

// One substring table over the built rows: the entries sorted by (value, row id); entries with the
// high bits (value >> low_bits) = c are [dir[c], dir[c + 1]). Packed (the row ids and the low bits
// fit in 32 bits together: auto's substrings up to about 2^29 rows), an entry of `ids` is
// the row id with the value's low bits above it, so a cell's scan reads its ids too; else `ids` holds
// the bare ids and low64 the low bits.
struct Table {
  std::uint32_t width = 0, low_bits = 0;
  std::uint32_t id_bits = 32;  // packed (< 32): the low id_bits bits of an entry are the row id
  HugeVector<std::uint32_t> dir, ids;
  HugeVector<std::uint64_t> low64;
  KeyFilter filter;

  bool packed() const { return id_bits < 32; }
  std::size_t cell_of(std::uint64_t value) const {
    return low_bits >= 64 ? 0 : static_cast<std::size_t>(value >> low_bits);
  }
  std::uint64_t low_of(std::size_t j) const { return packed() ? ids[j] >> id_bits : low64[j]; }
  std::uint64_t low_mask() const { return low_bits == 0 ? 0 : (~std::uint64_t{0} >> (64 - low_bits)); }
  // The entries of the rows whose substring is `value`, from the entries [a, b) of its directory cell.
  Bucket run(std::uint64_t value, std::uint32_t a, std::uint32_t b) const {
    const std::uint64_t lo = value & low_mask();
    std::uint32_t j = a;
    if (packed()) {
      while (j < b && (ids[j] >> id_bits) < lo) ++j;
      std::uint32_t e = j;
      while (e < b && (ids[e] >> id_bits) == lo) ++e;
      return {ids.data() + j, e - j};
    }
    while (j < b && low64[j] < lo) ++j;
    std::uint32_t e = j;
    while (e < b && low64[e] == lo) ++e;
    return {ids.data() + j, e - j};
  }
  std::uint64_t memory_bytes() const {
    return (dir.capacity() + ids.capacity()) * sizeof(std::uint32_t) + low64.capacity() * sizeof(std::uint64_t) +
           filter.memory_bytes();
  }
  // Non-empty buckets, the largest, and the sum of squared bucket sizes (a row's bucket holds on
  // average sum / rows rows: the collisions a query like the stored rows meets at radius 0).
  struct Counts {
    std::uint64_t buckets = 0, largest = 0;
    double squares = 0;
  };
  Counts counts() const {
    Counts c;
    for (std::size_t j = 0; j < ids.size();) {
      std::size_t e = j + 1;
      const auto cell = static_cast<std::size_t>(std::upper_bound(dir.begin(), dir.end(), j) - dir.begin());
      while (e < ids.size() && e < dir[cell] && low_of(e) == low_of(j)) ++e;
      ++c.buckets;
      c.largest = std::max<std::uint64_t>(c.largest, e - j);
      c.squares += static_cast<double>(e - j) * static_cast<double>(e - j);
      j = e;
    }
    return c;
  }
};

// The bits of a row id among n >= 1 rows (a packed entry's low bits, Table).
std::uint32_t id_bits_for(std::size_t n) { return std::max(1U, static_cast<std::uint32_t>(std::bit_width(n - 1))); }

struct Probe {
  std::uint32_t table = 0, a = 0, b = 0;
  std::uint64_t key = 0;
};

// Per-worker buffers of one query.
struct Scratch {
  std::vector<std::uint64_t> seen;        // per database row: already a candidate of this query descriptor
  std::vector<Probe> probes;              // of one query descriptor
  std::vector<Bucket> buckets;            // their non-empty buckets
  std::vector<std::uint32_t> candidates;  // new row ids
  std::vector<std::uint32_t> dist, tmp;   // brute-force block distances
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
    set_layout(substring_widths(bits_, fixed_ == kAuto ? auto_substrings(bits_, 0) : fixed_), identity_order(bits_));
  }

  nlohmann::json params() const override { return {{"substrings", param_}}; }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;

  std::uint64_t memory_bytes() const override {
    std::uint64_t bytes = rows_.memory_bytes() + keys_.memory_bytes();
    for (const auto& t : tables_) bytes += t.memory_bytes();
    return bytes;
  }

  // vpr-inspect: M, the widths, whether the bit order was learned, the radii at the paper's
  // threshold (floor(0.1 x bits) - 1), the rows in the tables and pending, per table the non-empty
  // buckets, the largest bucket, the mean bucket size a row meets and whether its entries are
  // packed (Table), the largest bucket of all.
  nlohmann::json stats() const override {
    std::vector<std::uint64_t> buckets, largest;
    std::vector<double> mean;
    std::vector<bool> packed;
    for (const auto& t : tables_) {
      packed.push_back(t.packed());
      const auto c = t.counts();
      buckets.push_back(c.buckets);
      largest.push_back(c.largest);
      mean.push_back(built_ == 0 ? 0.0 : std::round(10 * c.squares / static_cast<double>(built_)) / 10);
    }
    const std::uint32_t t0 = threshold_from_ratio(0.1, metric().max_distance());
    return {{"substrings", widths_.size()},
            {"widths", widths_},
            {"bit_order", keys_.identity() ? "identity" : "learned"},
            {"radii", {{"threshold", t0}, {"radius", substring_radii(widths_, t0)}}},
            {"picked_for_rows", picked_for_},
            {"rows", rows_.rows()},
            {"rows_in_tables", built_},
            {"buckets", buckets},
            {"largest_buckets", largest},
            {"mean_bucket_of_a_row", mean},
            {"packed", packed},
            {"largest_bucket", largest.empty() ? 0 : *std::max_element(largest.begin(), largest.end())},
            {"kernel", metric().kernel().name}};
  }

  void save_payload(PayloadWriter& out) const override {
    out.put(static_cast<std::uint32_t>(metric().row_words()));
    out.put(static_cast<std::uint32_t>(widths_.size()));
    for (std::uint32_t w : widths_) out.put(w);
    for (std::uint32_t b : order_) out.put(b);
    out.put(picked_for_);
    rows_.save(out);
  }

  void load_payload(PayloadReader& in) override;

  void train(const TrainContext& context) override {
    (void)context;
    const std::size_t n = rows_.rows();
    if (n > built_ && (n - built_) * kPendingShare > built_) build(n);
  }

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override { rows_.append(image, rows, "mih"); }

 private:
  void set_layout(const std::vector<std::uint32_t>& widths, const std::vector<std::uint32_t>& order) {
    widths_ = widths;
    order_ = order;
    first_.clear();
    std::uint32_t first = 0;
    for (std::uint32_t w : widths_) {
      first_.push_back(first);
      first += w;
    }
    keys_.set(order_, widths_, first_);
  }

  // The tables over rows [0, n), learning the layout first when the rows have doubled since it was
  // last learned. Counting sort: count the directory cells, then place the entries in row order,
  // then sort each cell by its low bits (stable, so ids stay in order). The old tables go first (a
  // failure leaves every row pending: still exact).
  void build(std::size_t n);

  // The pairs within the threshold of query descriptor i (row `qrow`) among the table rows below
  // `limit`.
  void pairs_of(const std::uint64_t* qrow, std::uint32_t i, const std::vector<int>& radii, std::uint64_t limit,
                std::uint32_t threshold, Scratch& s) const;
  // The pairs within the threshold of query descriptors [q0, q1) (rows `qrows`) among rows
  // [from, to), by brute force.
  void scan(const BitMatrix& qrows, std::size_t q0, std::size_t q1, std::uint64_t from, std::uint64_t to,
            std::uint32_t threshold, Scratch& s) const;

  nlohmann::json param_;          // the parameter: "auto" or a number
  std::uint32_t bits_;            // descriptor bits (segment 0)
  std::uint32_t fixed_ = kAuto;   // M, or kAuto
  std::uint64_t picked_for_ = 0;  // the row count the layout was last learned for
  std::vector<std::uint32_t> widths_, first_, order_;
  SubstringKeys keys_;
  std::vector<Table> tables_;
  std::size_t built_ = 0;  // rows [0, built_) are in the tables, the rest pending
  Rows rows_;
};

void MultiIndex::build(std::size_t n) {
  tables_.clear();
  built_ = 0;
  if (n == 0) return;
  if (picked_for_ == 0 || n >= 2 * picked_for_) {
    const auto widths = substring_widths(bits_, fixed_ == kAuto ? auto_substrings(bits_, n) : fixed_);
    set_layout(widths, learn_order(rows_, n, bits_, widths));
    picked_for_ = n;
  }
  const std::size_t m = widths_.size();
  const auto log_n = static_cast<std::uint32_t>(std::bit_width(n - 1));  // ceil(log2 n)
  const std::uint32_t id_bits = id_bits_for(n);
  const std::uint32_t room = id_bits < 32 ? 32 - id_bits : 0;              // low bits that fit above an id
  std::vector<Table> tables(m);
  for (std::size_t t = 0; t < m; ++t) {
    Table& tab = tables[t];
    tab.width = widths_[t];
    // About 8 entries per directory cell; low bits in one byte when that keeps the directory within
    // 2^(log n + 2) cells; more cells when that makes the low bits fit above the row ids and takes
    // at most one cell per row (4 bytes, less than the 8 of low bits apart).
    const std::uint32_t ideal = log_n > 3 ? log_n - 3 : 0;
    std::uint32_t cell_bits = std::min(tab.width, std::max(ideal, tab.width > 8 ? tab.width - 8 : 0));
    if (cell_bits > ideal + 5) cell_bits = std::min(tab.width, ideal);
    if (tab.width - cell_bits > room && tab.width - room <= log_n) cell_bits = tab.width - room;
    tab.low_bits = tab.width - cell_bits;
    if (tab.low_bits <= room) tab.id_bits = id_bits;
    tab.dir.assign((std::size_t{1} << cell_bits) + 1, 0);
    tab.ids.resize(n);
    tab.filter.size_for(tab.width, n);
  }
  // Per table (its directory and filter stay in cache): the values; the entries in order of their
  // low bits, then (stable) of their cell; so by value, then row id. Low bits of more than a byte
  // (or not packed): the entries by cell, then each cell sorted.
  std::vector<std::uint64_t> keys(n), by_low(n);
  std::vector<std::uint32_t> ids_by_low(n);
  std::vector<std::pair<std::uint64_t, std::uint32_t>> cell;
  constexpr std::size_t kAhead = 32;
  for (std::size_t t = 0; t < m; ++t) {
    Table& tab = tables[t];
    const std::uint64_t mask = tab.low_mask();
    std::vector<std::uint32_t> lows(tab.packed() && tab.low_bits <= 8 ? 257 : 0, 0);
    for (std::size_t r = 0; r < n; ++r) keys[r] = keys_.key(rows_.row(r), t);
    // The directory and the filter are accessed at random (megabytes at 10^7 rows): prefetched
    // kAhead rows ahead, so the misses overlap.
    for (std::size_t r = 0; r < n; ++r) {
      if (r + kAhead < n) {
        __builtin_prefetch(tab.dir.data() + tab.cell_of(keys[r + kAhead]) + 1, 1);
        tab.filter.prefetch(keys[r + kAhead]);
      }
      const std::uint64_t key = keys[r];
      ++tab.dir[tab.cell_of(key) + 1];
      if (!lows.empty()) ++lows[(key & mask) + 1];
      tab.filter.set(key);
    }
    for (std::size_t c = 1; c < tab.dir.size(); ++c) tab.dir[c] += tab.dir[c - 1];
    if (!lows.empty()) {
      for (std::size_t c = 1; c < lows.size(); ++c) lows[c] += lows[c - 1];
      for (std::size_t r = 0; r < n; ++r) {
        const std::uint32_t j = lows[keys[r] & mask]++;
        by_low[j] = keys[r];
        ids_by_low[j] = static_cast<std::uint32_t>(r);
      }
      for (std::size_t j = 0; j < n; ++j) {
        if (j + 2 * kAhead < n) __builtin_prefetch(tab.dir.data() + tab.cell_of(by_low[j + 2 * kAhead]), 1);
        if (j + kAhead < n) __builtin_prefetch(tab.ids.data() + tab.dir[tab.cell_of(by_low[j + kAhead])], 1);
        const std::uint32_t at = tab.dir[tab.cell_of(by_low[j])]++;
        tab.ids[at] = ids_by_low[j] | (static_cast<std::uint32_t>(by_low[j] & mask) << id_bits);
      }
    } else {
      tab.low64.resize(n);  // packed: only while the cells are sorted
      for (std::size_t r = 0; r < n; ++r) {
        const std::uint32_t at = tab.dir[tab.cell_of(keys[r])]++;
        tab.ids[at] = static_cast<std::uint32_t>(r);
        tab.low64[at] = keys[r] & mask;
      }
    }
    // dir[c] is now the end of cell c: shift to starts.
    for (std::size_t c = tab.dir.size() - 1; c > 0; --c) tab.dir[c] = tab.dir[c - 1];
    tab.dir[0] = 0;
    if (!lows.empty()) continue;
    for (std::size_t c = 0; c + 1 < tab.dir.size(); ++c) {
      const std::uint32_t a = tab.dir[c], b = tab.dir[c + 1];
      if (b - a < 2) continue;
      cell.clear();
      for (std::uint32_t j = a; j < b; ++j) cell.emplace_back(tab.low64[j], tab.ids[j]);
      std::sort(cell.begin(), cell.end());  // ids are distinct: (low, id) orders strictly
      for (std::uint32_t j = a; j < b; ++j) {
        tab.low64[j] = cell[j - a].first;
        tab.ids[j] = cell[j - a].second;
      }
    }
    if (tab.packed()) {
      for (std::size_t j = 0; j < n; ++j) tab.ids[j] |= static_cast<std::uint32_t>(tab.low64[j]) << id_bits;
      HugeVector<std::uint64_t>().swap(tab.low64);
    }
  }
  tables_ = std::move(tables);
  built_ = n;
}

void MultiIndex::pairs_of(const std::uint64_t* qrow, std::uint32_t i, const std::vector<int>& radii,
                          std::uint64_t limit, std::uint32_t threshold, Scratch& s) const {
  const Metric& m = metric();
  // In stages, so that the random accesses of one stage overlap (memory latency is the cost): (1)
  // every probe value of every table, its filter word prefetched; (2) the filter-positive ones, their
  // directory cells prefetched; (3) the non-empty cells, their low bits prefetched; (4) the runs of
  // the value, their ids prefetched; (5) the new ids among them (a bitset over the rows), rows
  // prefetched a few candidates ahead of (6) the exact distances.
  s.probes.clear();
  for (std::size_t t = 0; t < tables_.size(); ++t) {
    if (radii[t] < 0) continue;
    const Table& table = tables_[t];
    auto add = [&](std::uint64_t key) {
      table.filter.prefetch(key);
      s.probes.push_back({static_cast<std::uint32_t>(t), 0, 0, key});
    };
    within(keys_.key_by_bits(qrow, t), 0, widths_[t], radii[t], add);
  }
  std::size_t kept = 0;
  for (const Probe& probe : s.probes) {
    const Table& table = tables_[probe.table];
    if (!table.filter.maybe_has(probe.key)) continue;
    __builtin_prefetch(table.dir.data() + table.cell_of(probe.key));
    s.probes[kept++] = probe;
  }
  std::size_t cells = 0;
  for (std::size_t k = 0; k < kept; ++k) {
    Probe probe = s.probes[k];
    const Table& table = tables_[probe.table];
    const std::size_t c = table.cell_of(probe.key);
    probe.a = table.dir[c];
    probe.b = table.dir[c + 1];
    if (probe.a == probe.b) continue;
    if (table.packed())
      __builtin_prefetch(table.ids.data() + probe.a);
    else
      __builtin_prefetch(table.low64.data() + probe.a);
    s.probes[cells++] = probe;
  }
  s.buckets.clear();
  for (std::size_t k = 0; k < cells; ++k) {
    const Probe& probe = s.probes[k];
    const Bucket b = tables_[probe.table].run(probe.key, probe.a, probe.b);
    if (b.second == 0) continue;
    if (!tables_[probe.table].packed()) __builtin_prefetch(b.first);  // packed: read by the scan
    s.buckets.push_back(b);
  }
  std::uint64_t* seen = s.seen.data();
  s.candidates.clear();
  // Bare ids are below 2^id_bits too, so one mask serves the buckets of every table.
  const std::uint32_t id_bits = id_bits_for(built_);
  collect_new(s.buckets, limit, seen, s.candidates, id_bits < 32 ? (std::uint32_t{1} << id_bits) - 1 : ~0U);
  constexpr std::size_t kAhead = 16;
  const std::size_t nc = s.candidates.size();
  for (std::size_t j = 0; j < std::min(nc, kAhead); ++j) __builtin_prefetch(rows_.row(s.candidates[j]));
  for (std::size_t j = 0; j < nc; ++j) {
    if (j + kAhead < nc) __builtin_prefetch(rows_.row(s.candidates[j + kAhead]));
    const std::uint32_t id = s.candidates[j];
    const std::uint32_t d = m.distance(qrow, rows_.row(id));
    if (d <= threshold) s.pairs.push_back({id, d, i, false});
    seen[id >> 6] &= ~(std::uint64_t{1} << (id & 63U));
  }
}

void MultiIndex::scan(const BitMatrix& qrows, std::size_t q0, std::size_t q1, std::uint64_t from, std::uint64_t to,
                      std::uint32_t threshold, Scratch& s) const {
  constexpr std::size_t kRows = 2048;
  const std::size_t nq = q1 - q0, stride = rows_.stride;
  for (std::uint64_t r0 = from; r0 < to; r0 += kRows) {
    const std::size_t nr = static_cast<std::size_t>(std::min<std::uint64_t>(kRows, to - r0));
    s.dist.resize(nq * nr);
    metric().many_to_many(qrows.row(q0), nq, qrows.stride_words(), rows_.row(r0), nr, stride, s.dist.data(), s.tmp);
    for (std::size_t i = 0; i < nq; ++i)
      for (std::size_t j = 0; j < nr; ++j)
        if (const std::uint32_t d = s.dist[i * nr + j]; d <= threshold)
          s.pairs.push_back({static_cast<std::uint32_t>(r0 + j), d, static_cast<std::uint32_t>(q0 + i), false});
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
  // Brute force when the probes of a query descriptor would outnumber the rows, or pass 2^20 (which
  // bounds its probe list to 32 MiB); and always for the pending rows.
  const std::uint64_t table_limit =
      probes >= static_cast<double>(id_limit) || probes > 1048576.0 ? 0 : std::min<std::uint64_t>(id_limit, built_);

  // Workers take blocks of query descriptors; each collects its pairs.
  constexpr std::size_t kBlock = 16;
  const std::size_t blocks = (nq + kBlock - 1) / kBlock;
  const unsigned threads = std::max(1U, std::min<unsigned>(options.threads, static_cast<unsigned>(blocks)));
  std::vector<Scratch> scratch(threads);
  for (Scratch& s : scratch) {
    if (table_limit > 0) s.seen.assign((table_limit + 63) / 64, 0);
  }
  parallel_for(blocks, threads, [&](std::size_t b, unsigned worker) {
    const std::size_t q0 = b * kBlock, q1 = std::min(nq, (b + 1) * kBlock);
    if (table_limit > 0)
      for (std::size_t i = q0; i < q1; ++i)
        pairs_of(rows.row(i), static_cast<std::uint32_t>(i), radii, table_limit, options.threshold, scratch[worker]);
    scan(rows, q0, q1, table_limit, id_limit, options.threshold, scratch[worker]);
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
  // 1.3 stores the bit order; a 1.2 payload's substrings are runs of consecutive bits (the identity).
  const bool v12 = in.minor_version() <= 2;
  std::vector<std::uint32_t> order = identity_order(bits_);
  if (!v12) {
    std::vector<bool> used(bits_, false);
    for (std::uint32_t j = 0; j < bits_; ++j) {
      const auto b = in.get<std::uint32_t>(what + " bit order");
      if (b >= bits_ || used[b])
        in.fail(what + ": bit order entry " + std::to_string(j) + " is " + std::to_string(b) +
                (b >= bits_ ? ", beyond the " + std::to_string(bits_) + " descriptor bits" : ", a bit already placed"));
      used[b] = true;
      order[j] = b;
    }
  }
  const auto picked = in.get<std::uint64_t>(what);
  const auto count = in.get<std::uint64_t>(what);
  if (count != descriptors())
    in.fail(what + ": " + std::to_string(count) + " rows, the image table has " + std::to_string(descriptors()) +
            " descriptors");
  if (count > std::numeric_limits<std::uint32_t>::max()) in.fail(what + ": more than 2^32 - 1 rows");
  if (picked > count)
    in.fail(what + ": substrings picked for " + std::to_string(picked) + " of " + std::to_string(count) + " rows");
  if (v12 && fixed_ != kAuto && picked != 0)
    in.fail(what + ": a fixed substring count picked for " + std::to_string(picked) + " rows");
  Rows loaded;
  loaded.load(in, metric(), count, images(), what);

  // The tables are rebuilt from the rows with the stored layout (ids in row order).
  rows_ = std::move(loaded);
  set_layout(widths, order);
  picked_for_ = picked;
  if (picked_for_ == 0 && count > 0) picked_for_ = count;  // a 1.2 fixed-count file: keep its layout
  build(rows_.rows());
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
  m.scores = {"mutual", "nearest"};
  m.summary =
      "multi-index hashing (Norouzi et al. 2012): substring hash tables probed within radii that cannot miss a "
      "pair within the threshold, candidates verified; exact, the answer of bf";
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

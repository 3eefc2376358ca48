// Multi-probe LSH (Lv et al., VLDB 2007) for binary descriptors, as FLANN's LSH for binary codes
// does it; payload formats/index.md sec. 4.3.
//
// Each of `tables` hash tables keys a descriptor by `key` bits of its packed row (descriptor and
// weighted-cue segments, never padding) at positions sampled from the seed (formats/index.md sec. 4.3
// defines the sampling from raw std::mt19937_64 output, so it is the same on every platform). A query
// descriptor probes, in every table, the bucket of its key and every bucket whose key differs in at
// most `probe` bits (1 + K + K(K-1)/2 buckets at level 2). Each database descriptor found is checked
// once per query descriptor (a per-thread stamp array) with the exact distance; the query descriptor
// votes once for every database image (position < limit) with a candidate within the threshold.
//
// Storage: the packed rows once (as bf), the image of every row, and per table a BucketMap
// (search/buckets.hpp: open addressing, 12-byte slots, buckets as sorted runs of u32 row ids in one
// pool, an occupancy filter), so adding is amortised O(tables) per descriptor and never rebuilds the
// tables, and the image limit ends a bucket's scan.
//
// Query cost is memory latency (random slots, pools and rows): per query descriptor the probes are
// filtered, their slots prefetched, then their buckets prefetched, then the new candidates' rows
// prefetched ahead of the distance loop; the large arrays live on transparent huge pages. At KITTI
// scale (bench_lsh) that took the query from ~290 to ~95 ms per frame.
#include <vpr/search/lsh/lsh.hpp>

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/buckets.hpp>
#include <vpr/search/payload.hpp>
#include <vpr/search/votes.hpp>

namespace vpr::search::lsh {

namespace {

// One hash table: the row bits of its key (LSB first) and its buckets (search/buckets.hpp).
struct Table {
  std::vector<std::uint32_t> word;   // per key bit: row word of its position
  std::vector<std::uint32_t> shift;  // per key bit: bit within the word
  BucketMap<std::uint32_t> map;

  std::uint32_t key_of(const std::uint64_t* row) const {
    std::uint32_t key = 0;
    for (std::size_t k = 0; k < word.size(); ++k)
      key |= static_cast<std::uint32_t>((row[word[k]] >> shift[k]) & 1U) << k;
    return key;
  }
};

// floor(x * n / 2^64): the high word of the 128-bit product, from 32-bit halves.
std::uint64_t mul_high(std::uint64_t x, std::uint64_t n) {
  const std::uint64_t xl = x & 0xFFFFFFFFU, xh = x >> 32, nl = n & 0xFFFFFFFFU, nh = n >> 32;
  const std::uint64_t ll = xl * nl, lh = xl * nh, hl = xh * nl, hh = xh * nh;
  const std::uint64_t mid = (ll >> 32) + (lh & 0xFFFFFFFFU) + (hl & 0xFFFFFFFFU);
  return hh + (lh >> 32) + (hl >> 32) + (mid >> 32);
}

// The sampled bit positions (formats/index.md sec. 4.3): per table a partial Fisher-Yates shuffle
// of the row's valid bit positions, one engine over all tables.
std::vector<std::vector<std::uint32_t>> sample_positions(const std::vector<std::uint32_t>& valid, std::uint32_t tables,
                                                         std::uint32_t key, std::uint64_t seed) {
  std::mt19937_64 engine(seed);
  std::vector<std::vector<std::uint32_t>> out(tables);
  const std::size_t n = valid.size();
  for (std::uint32_t t = 0; t < tables; ++t) {
    std::vector<std::uint32_t> a = valid;
    for (std::uint32_t k = 0; k < key; ++k) {
      const std::uint64_t x = engine();
      const auto j = k + static_cast<std::size_t>(mul_high(x, n - k));
      std::swap(a[k], a[j]);
      out[t].push_back(a[k]);
    }
  }
  return out;
}

// Every key xor mask with popcount(mask) <= level, by level, masks in increasing order within one.
std::vector<std::uint32_t> probe_masks(std::uint32_t key, std::uint32_t level) {
  std::vector<std::uint32_t> masks{0};
  for (std::uint32_t l = 1; l <= level && l <= key; ++l) {
    const std::size_t from = masks.size();
    // All l-subsets of the key bits, in increasing numeric order of the mask.
    const std::uint64_t limit = std::uint64_t{1} << key;
    for (std::uint64_t m = (std::uint64_t{1} << l) - 1; m < limit;) {
      masks.push_back(static_cast<std::uint32_t>(m));
      const std::uint64_t c = m & (~m + 1), r = m + c;  // Gosper's hack: the next mask with l bits
      m = (((r ^ m) >> 2) / c) | r;
    }
    std::sort(masks.begin() + static_cast<std::ptrdiff_t>(from), masks.end());
  }
  return masks;
}

// The candidates within the threshold of plain rows (distance = Hamming distance of `words` words),
// appended to `near`; hardware POPCNT inlined (the caller checks the CPU has it: any kernel but
// "generic"). Rows are prefetched kAhead candidates ahead.
constexpr std::size_t kAhead = 16;
__attribute__((target("popcnt"))) void near_plain_popcnt(const std::uint64_t* q, const std::uint64_t* rows,
                                                         std::size_t stride, std::size_t words,
                                                         const std::uint32_t* cand, std::size_t nc,
                                                         std::uint32_t threshold, std::vector<std::uint32_t>& near) {
  for (std::size_t j = 0; j < std::min(nc, kAhead); ++j) __builtin_prefetch(rows + cand[j] * stride);
  for (std::size_t j = 0; j < nc; ++j) {
    if (j + kAhead < nc) __builtin_prefetch(rows + cand[j + kAhead] * stride);
    const std::uint64_t* r = rows + cand[j] * stride;
    std::uint32_t d = 0;
    for (std::size_t w = 0; w < words; ++w) d += static_cast<std::uint32_t>(__builtin_popcountll(q[w] ^ r[w]));
    if (d <= threshold) near.push_back(cand[j]);
  }
}

// The same with the metric's distance (weighted cues, or a CPU without POPCNT).
void near_metric(const Metric& m, const std::uint64_t* q, const std::uint64_t* rows, std::size_t stride,
                 const std::uint32_t* cand, std::size_t nc, std::uint32_t threshold, std::vector<std::uint32_t>& near) {
  for (std::size_t j = 0; j < std::min(nc, kAhead); ++j) __builtin_prefetch(rows + cand[j] * stride);
  for (std::size_t j = 0; j < nc; ++j) {
    if (j + kAhead < nc) __builtin_prefetch(rows + cand[j + kAhead] * stride);
    if (m.distance(q, rows + cand[j] * stride) <= threshold) near.push_back(cand[j]);
  }
}

// Per-thread query bookkeeping. `seen` is a bitset over the database rows: the bits of one query
// descriptor's candidates are set as they are found and cleared (from the candidate list) before the
// next query descriptor, and by the query's cleanup however it ends. Image stamps come from a
// per-thread clock that grows with every query descriptor of every query, so a stamp left by an
// earlier query (of any index) never equals the current one; when the 32-bit clock wraps, they are
// zeroed. Counters are zeroed after each query for the images that were voted for.
struct Scratch {
  std::vector<std::uint64_t> seen;  // per database row: checked for the current query descriptor
  ImageVotes votes;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> probes;  // (table, key) of one query descriptor
  std::vector<Bucket> buckets;                                  // their non-empty buckets
  std::vector<std::uint32_t> candidates;                        // new row ids of one query descriptor
  std::vector<std::uint32_t> near;                              // those within the threshold
  void clear_seen() {
    for (std::uint32_t id : candidates) seen[id >> 6] &= ~(std::uint64_t{1} << (id & 63U));
    candidates.clear();
  }
};

class LshIndex final : public Index {
 public:
  LshIndex(const Header& layout, std::uint32_t tables, std::uint32_t key, std::uint32_t probe, std::uint64_t seed)
      : Index("lsh", layout), tables_(tables), key_(key), probe_(probe), seed_(seed) {
    rows_.stride = metric().row_words();
    for (const Segment& s : metric().segments())
      for (std::uint32_t b = 0; b < s.bits; ++b) valid_.push_back(static_cast<std::uint32_t>(s.word * 64 + b));
    if (valid_.size() < key_)
      throw UsageError("lsh: keys of " + std::to_string(key_) +
                       " bits need at least as many descriptor bits, the layout has " + std::to_string(valid_.size()));
    set_positions(sample_positions(valid_, tables_, key_, seed_));
    masks_ = probe_masks(key_, probe_);
  }

  nlohmann::json params() const override {
    return {{"key", static_cast<std::int64_t>(key_)},
            {"probe", static_cast<std::int64_t>(probe_)},
            {"seed", static_cast<std::int64_t>(seed_)},
            {"tables", static_cast<std::int64_t>(tables_)}};
  }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;

  std::uint64_t memory_bytes() const override {
    std::uint64_t bytes = rows_.memory_bytes() + masks_.capacity() * sizeof(std::uint32_t);
    for (const Table& t : tables_data_)
      bytes += t.map.memory_bytes() + (t.word.capacity() + t.shift.capacity()) * sizeof(std::uint32_t);
    return bytes;
  }

  nlohmann::json stats() const override {
    nlohmann::json buckets = nlohmann::json::array();
    std::uint64_t nonempty = 0, total = 0, max = 0;
    for (const Table& t : tables_data_) {
      const auto c = t.map.counts();
      buckets.push_back(c.buckets);
      nonempty += c.buckets;
      total += c.ids;
      max = std::max(max, c.largest);
    }
    return {
        {"tables", tables_},
        {"key_bits", key_},
        {"probe", probe_},
        {"probes_per_table", masks_.size()},
        {"rows", rows_.rows()},
        {"buckets", buckets},
        {"bucket_size",
         {{"mean", nonempty == 0 ? 0.0 : static_cast<double>(total) / static_cast<double>(nonempty)}, {"max", max}}}};
  }

  void save_payload(PayloadWriter& out) const override {
    out.put(static_cast<std::uint32_t>(metric().row_words()));
    out.put(tables_);
    out.put(key_);
    for (const Table& t : tables_data_)
      for (std::size_t k = 0; k < key_; ++k) out.put(static_cast<std::uint32_t>(t.word[k] * 64 + t.shift[k]));
    rows_.save(out);
  }

  void load_payload(PayloadReader& in) override;

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override {
    const std::size_t base = rows_.rows();
    rows_.append(image, rows, "lsh");
    try {
      insert_rows(base, rows_.rows());
    } catch (...) {  // out of memory: leave the index as it was (Index::add drops the image)
      for (Table& t : tables_data_) t.map.drop_from(static_cast<std::uint32_t>(base));
      rows_.truncate(image);
      throw;
    }
  }

 private:
  void set_positions(const std::vector<std::vector<std::uint32_t>>& positions) {
    tables_data_.assign(tables_, Table{});
    for (std::uint32_t t = 0; t < tables_; ++t)
      for (std::uint32_t p : positions[t]) {
        tables_data_[t].word.push_back(p / 64);
        tables_data_[t].shift.push_back(p % 64);
      }
    for (Table& t : tables_data_) t.map = BucketMap<std::uint32_t>(key_);
  }

  void insert_rows(std::size_t from, std::size_t to) {
    for (Table& t : tables_data_) {
      for (std::size_t r = from; r < to; ++r)
        t.map.insert(t.key_of(rows_.row(r)), static_cast<std::uint32_t>(r), "lsh");
      t.map.maybe_compact();
    }
  }

  std::uint32_t tables_, key_, probe_;
  std::uint64_t seed_;
  std::vector<std::uint32_t> valid_;  // the row's valid bit positions, in order
  std::vector<std::uint32_t> masks_;  // probe masks
  std::vector<Table> tables_data_;
  Rows rows_;
};

std::vector<Hit> LshIndex::query(const ImageRecord& q, const QueryOptions& options) const {
  resolve_score(options.score);
  const BitMatrix rows = metric().pack(q);
  const std::size_t nq = rows.rows();
  const std::size_t limit = std::min(options.limit, images().size());
  if (nq == 0 || limit == 0) return {};
  // Rows of images < limit are the ids below rows_.offsets[limit].
  const std::uint64_t id_limit = rows_.offsets[limit];

  thread_local Scratch tls;
  Scratch& s = tls;
  if (s.seen.size() * 64 < rows_.rows()) s.seen.resize((rows_.rows() + 63) / 64, 0);
  s.votes.start(limit);
  // Clears the rows' seen bits however the query ends.
  struct Cleanup {
    Scratch& s;
    ~Cleanup() { s.clear_seen(); }
  } cleanup{s};

  const Metric& m = metric();
  const bool popcnt = m.plain() && std::strcmp(m.kernel().name, "generic") != 0;
  const std::size_t words = m.row_words();
  const std::uint32_t threshold = options.threshold;
  const std::uint32_t* image_of = rows_.image_of.data();
  std::uint64_t* seen = s.seen.data();

  // Per query descriptor: (1) the filter-positive probe keys of every table, their home slots
  // prefetched; (2) their buckets' ids, each new one (stamp) a candidate; (3) the candidates' exact
  // distances, rows prefetched a few candidates ahead (rows are scattered over the whole index).
  const std::size_t stride = rows_.stride;
  const std::uint64_t* all_rows = rows_.data();
  for (std::size_t i = 0; i < nq; ++i) {
    const std::uint64_t* row = rows.row(i);
    s.probes.clear();
    for (std::uint32_t t = 0; t < tables_data_.size(); ++t) {
      const Table& tab = tables_data_[t];
      const std::uint32_t key = tab.key_of(row);
      for (std::uint32_t mask : masks_) {
        const std::uint32_t k = key ^ mask;
        if (!tab.map.maybe_has(k)) continue;
        __builtin_prefetch(tab.map.slots.data() + tab.map.home(k));
        s.probes.push_back({t, k});
      }
    }
    s.buckets.clear();
    for (const auto& [t, k] : s.probes) {
      const Table& tab = tables_data_[t];
      const auto* slot = tab.map.find(k);
      if (slot == nullptr || slot->size == 0) continue;
      const std::uint32_t* ids = tab.map.pool.data() + slot->start;
      __builtin_prefetch(ids);
      s.buckets.push_back({ids, slot->size});
    }
    s.clear_seen();
    collect_new(s.buckets, id_limit, seen, s.candidates);
    s.near.clear();
    if (popcnt)
      near_plain_popcnt(row, all_rows, stride, words, s.candidates.data(), s.candidates.size(), threshold, s.near);
    else
      near_metric(m, row, all_rows, stride, s.candidates.data(), s.candidates.size(), threshold, s.near);
    s.votes.next_descriptor();
    for (std::uint32_t id : s.near) s.votes.vote(image_of[id]);
  }
  return s.votes.hits(nq);
}

void LshIndex::load_payload(PayloadReader& in) {
  const std::string what = "lsh payload";
  const auto r = in.get<std::uint32_t>(what);
  if (r != metric().row_words())
    in.fail(what + ": row words " + std::to_string(r) + ", the layout needs " + std::to_string(metric().row_words()));
  const auto tables = in.get<std::uint32_t>(what);
  const auto key = in.get<std::uint32_t>(what);
  if (tables != tables_ || key != key_)
    in.fail(what + ": " + std::to_string(tables) + " tables of " + std::to_string(key) +
            "-bit keys, the parameters say " + std::to_string(tables_) + " of " + std::to_string(key_));
  std::vector<std::uint8_t> is_valid(metric().row_words() * 64, 0);
  for (std::uint32_t p : valid_) is_valid[p] = 1;
  std::vector<std::vector<std::uint32_t>> positions(tables_);
  for (std::uint32_t t = 0; t < tables_; ++t) {
    std::vector<std::uint8_t> used(is_valid.size(), 0);
    for (std::uint32_t k = 0; k < key_; ++k) {
      const auto p = in.get<std::uint32_t>(what + " bit positions");
      const std::string where = what + ": table " + std::to_string(t) + " key bit " + std::to_string(k);
      if (p >= is_valid.size() || is_valid[p] == 0)
        in.fail(where + ": position " + std::to_string(p) + " is not a bit of the row (padding or beyond " +
                std::to_string(is_valid.size()) + ")");
      if (used[p] != 0) in.fail(where + ": position " + std::to_string(p) + " is used twice in one key");
      used[p] = 1;
      positions[t].push_back(p);
    }
  }
  const auto count = in.get<std::uint64_t>(what);
  if (count != descriptors())
    in.fail(what + ": " + std::to_string(count) + " rows, the image table has " + std::to_string(descriptors()) +
            " descriptors");
  if (count > std::numeric_limits<std::uint32_t>::max()) in.fail(what + ": more than 2^32 - 1 rows");
  Rows rows;
  rows.load(in, metric(), count, images(), what);

  // The tables are rebuilt from the rows (ids in row order, as incremental adds made them).
  set_positions(positions);
  rows_ = std::move(rows);
  insert_rows(0, rows_.rows());
}

}  // namespace

Method method() {
  Method m;
  m.name = "lsh";
  m.scores = {"votes"};
  m.summary =
      "multi-probe locality-sensitive hashing (Lv et al. 2007, as FLANN): hash tables over sampled bits, buckets "
      "within "
      "`probe` key bits probed, candidates checked exactly; approximate";
  m.params = {
      {"tables", Param::Type::integer, 10, 1, 64, false, "number of hash tables", {}, ""},
      {"key", Param::Type::integer, 20, 1, 32, false, "bits per key (sampled bit positions per table)", {}, ""},
      {"probe",
       Param::Type::integer,
       2,
       0,
       3,
       false,
       "multi-probe level: buckets whose keys differ in up to this many bits",
       {},
       ""},
      {"seed", Param::Type::integer, 0, 0, static_cast<double>(kMaxSeed), false, "seed of the sampled bit positions", {}, ""},
  };
  m.create = [](const nlohmann::json& params, const Header& layout) -> std::unique_ptr<Index> {
    return std::make_unique<LshIndex>(layout, static_cast<std::uint32_t>(params.at("tables").get<std::int64_t>()),
                                      static_cast<std::uint32_t>(params.at("key").get<std::int64_t>()),
                                      static_cast<std::uint32_t>(params.at("probe").get<std::int64_t>()),
                                      static_cast<std::uint64_t>(params.at("seed").get<std::int64_t>()));
  };
  return m;
}

}  // namespace vpr::search::lsh

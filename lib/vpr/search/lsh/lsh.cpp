// Multi-probe LSH (Lv et al., VLDB 2007) for binary descriptors, as FLANN's LSH for binary codes
// does it (REFERENCE.md sec. 3); payload formats/index.md sec. 4.3.
//
// Each of `tables` hash tables keys a descriptor by `key` bits of its packed row (descriptor and
// weighted-cue segments, never padding) at positions sampled from the seed (formats/index.md sec. 4.3
// defines the sampling from raw std::mt19937_64 output, so it is the same on every platform). A query
// descriptor probes, in every table, the bucket of its key and every bucket whose key differs in at
// most `probe` bits (1 + K + K(K-1)/2 buckets at level 2). Each database descriptor found is checked
// once per query descriptor (a per-thread stamp array) with the exact distance; the query descriptor
// votes once for every database image (position < limit) with a candidate within the threshold.
//
// Storage: the packed rows once (as bf), the image of every row, and per table an open-addressing
// hash map (linear probing, 12-byte slots: key, start, size) whose buckets are runs of u32 row ids in
// one pool per table. A bucket of size s owns bit_ceil(s) pool entries; when full it moves to the end
// of the pool with twice the room, and the pool is compacted when more than half of it is abandoned
// runs, so adding is amortised O(tables) per descriptor and never rebuilds the tables. Ids are
// appended in increasing order, so every bucket is sorted and the image limit ends a bucket's scan.
// An occupancy bitset per table rejects most probed keys (empty buckets) without touching the slots.
//
// Query cost is memory latency (random slots, pools and rows): per query descriptor the probes are
// filtered, their slots prefetched, then their buckets prefetched, then the new candidates' rows
// prefetched ahead of the distance loop; the large arrays live on transparent huge pages. At KITTI
// scale (bench_lsh) that took the query from ~290 to ~95 ms per frame.
#include <vpr/search/lsh/lsh.hpp>

#include <algorithm>
#include <bit>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/payload.hpp>
#include <vpr/search/votes.hpp>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace vpr::search::lsh {

namespace {

// Allocates blocks of 2 MiB or more 2 MiB-aligned and asks Linux for transparent huge pages before
// they are touched: queries access the rows, slots and pools at random, and with 4 KiB pages nearly
// every access of a large index also misses the TLB (about a quarter of the query time at KITTI scale).
template <class T>
struct HugeAlloc {
  using value_type = T;
  HugeAlloc() = default;
  template <class U>
  HugeAlloc(const HugeAlloc<U>&) {}  // NOLINT(google-explicit-constructor)
  static constexpr std::size_t kHuge = std::size_t{2} << 20;
  T* allocate(std::size_t n) {
    if (n > std::numeric_limits<std::size_t>::max() / sizeof(T) - kHuge) throw std::bad_alloc();
    const std::size_t bytes = n * sizeof(T);
    void* p = nullptr;
    if (bytes >= kHuge) {
      const std::size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
      p = std::aligned_alloc(kHuge, rounded);
#if defined(__linux__) && defined(MADV_HUGEPAGE)
      if (p != nullptr) madvise(p, rounded, MADV_HUGEPAGE);  // advice only: failure changes nothing
#endif
    } else {
      p = std::malloc(std::max<std::size_t>(1, bytes));
    }
    if (p == nullptr) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) noexcept { std::free(p); }
  template <class U>
  bool operator==(const HugeAlloc<U>&) const {
    return true;
  }
};
template <class T>
using HugeVector = std::vector<T, HugeAlloc<T>>;

// Packed rows of a fixed stride in one huge-page vector.
struct Rows {
  std::size_t stride = 0;
  HugeVector<std::uint64_t> words;
  std::size_t rows() const { return stride == 0 ? 0 : words.size() / stride; }
  const std::uint64_t* row(std::size_t r) const { return words.data() + r * stride; }
  const std::uint64_t* data() const { return words.data(); }
};

constexpr std::uint32_t kEmpty = std::numeric_limits<std::uint32_t>::max();
constexpr std::size_t kFilterLog = 22;  // at most 2^22 filter bits (512 KiB) per table

struct Slot {
  std::uint32_t key = 0;
  std::uint32_t start = kEmpty;  // first pool entry of the bucket; kEmpty = free slot
  std::uint32_t size = 0;        // ids in the bucket (0 only after an add was rolled back)
};

std::uint32_t room(std::uint32_t size) { return size == 0 ? 1U : std::bit_ceil(size); }

struct Table {
  std::vector<std::uint32_t> word;   // per key bit: row word of its position
  std::vector<std::uint32_t> shift;  // per key bit: bit within the word
  HugeVector<Slot> slots;            // power-of-two capacity
  unsigned log_capacity = 0;
  std::size_t used = 0;  // occupied slots
  HugeVector<std::uint32_t> pool;
  std::size_t live = 0;  // pool entries owned by buckets (the rest is abandoned)
  // Occupancy filter: bit f(key) is set for every key that has a bucket, f(key) = key for keys of at
  // most kFilterLog bits, else a hash. Most probed buckets are empty; the filter (128 KiB per table at
  // 20-bit keys, in cache) rejects them without touching the slots.
  std::vector<std::uint64_t> filter;
  unsigned filter_log = 0;

  void init_filter(std::size_t key_bits) {
    filter_log = static_cast<unsigned>(std::min<std::size_t>(key_bits, kFilterLog));
    filter.assign(std::max<std::size_t>(1, (std::size_t{1} << filter_log) / 64), 0);
  }
  std::size_t filter_bit(std::uint32_t key) const {
    if (filter_log == word.size()) return key;
    return static_cast<std::size_t>((std::uint64_t{key} * 0xD6E8FEB86659FD93ULL) >> (64 - filter_log));
  }
  bool maybe_has(std::uint32_t key) const {
    const std::size_t b = filter_bit(key);
    return ((filter[b >> 6] >> (b & 63U)) & 1U) != 0;
  }

  std::uint32_t key_of(const std::uint64_t* row) const {
    std::uint32_t key = 0;
    for (std::size_t k = 0; k < word.size(); ++k)
      key |= static_cast<std::uint32_t>((row[word[k]] >> shift[k]) & 1U) << k;
    return key;
  }
  std::size_t home(std::uint32_t key) const {
    return static_cast<std::size_t>((std::uint64_t{key} * 0x9E3779B97F4A7C15ULL) >> (64 - log_capacity));
  }
  const Slot* find(std::uint32_t key) const {
    if (slots.empty()) return nullptr;
    const std::size_t mask = slots.size() - 1;
    for (std::size_t h = home(key);; h = (h + 1) & mask) {
      const Slot& s = slots[h];
      if (s.start == kEmpty) return nullptr;
      if (s.key == key) return &s;
    }
  }
  Slot& find_or_claim(std::uint32_t key) {
    const std::size_t mask = slots.size() - 1;
    for (std::size_t h = home(key);; h = (h + 1) & mask) {
      Slot& s = slots[h];
      if (s.start == kEmpty || s.key == key) return s;
    }
  }
  // Room for one more bucket at a load factor of at most 0.7.
  void reserve_one() {
    if ((used + 1) * 10 <= slots.size() * 7) return;
    const unsigned log = slots.empty() ? 4U : log_capacity + 1;
    HugeVector<Slot> old(std::size_t{1} << log);
    old.swap(slots);
    log_capacity = log;
    for (const Slot& s : old)
      if (s.start != kEmpty) find_or_claim(s.key) = s;
  }
  void insert(std::uint32_t key, std::uint32_t id) {
    reserve_one();
    Slot& s = find_or_claim(key);
    if (s.start == kEmpty || s.size == room(s.size)) {  // new bucket, or a full one: a run of twice the room
      const std::uint32_t need = s.start == kEmpty ? 1U : 2 * room(s.size);
      if (pool.size() + need > kEmpty) throw UsageError("lsh: a hash table's bucket pool exceeds 2^32 entries");
      const auto at = static_cast<std::uint32_t>(pool.size());
      pool.resize(pool.size() + need);
      if (s.start == kEmpty) {
        s.key = key;
        s.size = 0;
        ++used;
        const std::size_t b = filter_bit(key);
        filter[b >> 6] |= std::uint64_t{1} << (b & 63U);
      } else {
        std::copy_n(pool.data() + s.start, s.size, pool.data() + at);
        live -= room(s.size);
      }
      s.start = at;
      live += need;
    }
    pool[s.start + s.size++] = id;
  }
  // Drops the abandoned runs when they are more than half of the pool.
  void maybe_compact() {
    if (pool.size() <= 2 * live + 4096) return;
    HugeVector<std::uint32_t> fresh;
    fresh.reserve(live);
    for (Slot& s : slots) {
      if (s.start == kEmpty) continue;
      const auto at = static_cast<std::uint32_t>(fresh.size());
      fresh.insert(fresh.end(), pool.begin() + s.start, pool.begin() + s.start + s.size);
      fresh.resize(fresh.size() + (room(s.size) - s.size));
      s.start = at;
    }
    pool.swap(fresh);
  }
  void clear_buckets() {
    std::fill(filter.begin(), filter.end(), 0);
    slots.clear();
    log_capacity = 0;
    used = 0;
    pool.clear();
    live = 0;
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
  std::vector<std::pair<std::uint32_t, std::uint32_t>> probes;          // (table, key) of one query descriptor
  std::vector<std::pair<const std::uint32_t*, std::uint32_t>> buckets;  // their non-empty buckets
  std::vector<std::uint32_t> candidates;                                // new row ids of one query descriptor
  std::vector<std::uint32_t> near;                                      // those within the threshold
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
  std::vector<std::string> scores() const override { return {"votes"}; }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;

  std::uint64_t memory_bytes() const override {
    std::uint64_t bytes = rows_.words.capacity() * sizeof(std::uint64_t) +
                          image_of_.capacity() * sizeof(std::uint32_t) + offsets_.capacity() * sizeof(std::uint64_t) +
                          masks_.capacity() * sizeof(std::uint32_t);
    for (const Table& t : tables_data_)
      bytes += t.slots.capacity() * sizeof(Slot) + t.pool.capacity() * sizeof(std::uint32_t) +
               (t.word.capacity() + t.shift.capacity()) * sizeof(std::uint32_t) +
               t.filter.capacity() * sizeof(std::uint64_t);
    return bytes;
  }

  nlohmann::json stats() const override {
    nlohmann::json buckets = nlohmann::json::array();
    std::uint64_t nonempty = 0, total = 0, max = 0;
    for (const Table& t : tables_data_) {
      std::uint64_t b = 0;
      for (const Slot& s : t.slots) {
        if (s.start == kEmpty || s.size == 0) continue;
        ++b;
        total += s.size;
        max = std::max<std::uint64_t>(max, s.size);
      }
      buckets.push_back(b);
      nonempty += b;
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
    out.put(static_cast<std::uint64_t>(rows_.rows()));
    out.write(rows_.words.data(), rows_.words.size() * sizeof(std::uint64_t));
  }

  void load_payload(PayloadReader& in) override;

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override {
    const std::size_t base = rows_.rows();
    const std::size_t n = rows.rows();
    if (base + n > std::numeric_limits<std::uint32_t>::max())
      throw UsageError("lsh: an index holds at most 2^32 - 1 descriptors");
    if (rows.stride_words() != rows_.stride) throw FormatError("lsh: rows of another width than the layout's");
    rows_.words.insert(rows_.words.end(), rows.data(), rows.data() + n * rows_.stride);
    try {
      image_of_.resize(base + n, image);
      offsets_.push_back(base + n);
      insert_rows(base, base + n);
    } catch (...) {  // out of memory: leave the index as it was (Index::add drops the image)
      for (Table& t : tables_data_)
        for (Slot& s : t.slots)
          while (s.start != kEmpty && s.size > 0 && t.pool[s.start + s.size - 1] >= base) --s.size;
      if (offsets_.size() > images().size()) offsets_.resize(images().size());  // images() still holds the new one
      image_of_.resize(base);
      rows_.words.resize(base * rows_.stride);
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
    for (Table& t : tables_data_) t.init_filter(key_);
  }

  void insert_rows(std::size_t from, std::size_t to) {
    for (Table& t : tables_data_) {
      for (std::size_t r = from; r < to; ++r) t.insert(t.key_of(rows_.row(r)), static_cast<std::uint32_t>(r));
      t.maybe_compact();
    }
  }

  std::uint32_t tables_, key_, probe_;
  std::uint64_t seed_;
  std::vector<std::uint32_t> valid_;  // the row's valid bit positions, in order
  std::vector<std::uint32_t> masks_;  // probe masks
  std::vector<Table> tables_data_;
  Rows rows_;
  std::vector<std::uint32_t> image_of_;    // per row: its image position
  std::vector<std::uint64_t> offsets_{0};  // image p's rows are [offsets_[p], offsets_[p + 1])
};

std::vector<Hit> LshIndex::query(const ImageRecord& q, const QueryOptions& options) const {
  resolve_score(options.score);
  const BitMatrix rows = metric().pack(q);
  const std::size_t nq = rows.rows();
  const std::size_t limit = std::min(options.limit, images().size());
  if (nq == 0 || limit == 0) return {};
  // Rows of images < limit are the ids below offsets_[limit].
  const std::uint64_t id_limit = offsets_[limit];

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
  const std::uint32_t* image_of = image_of_.data();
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
        if (!tab.maybe_has(k)) continue;
        __builtin_prefetch(tab.slots.data() + tab.home(k));
        s.probes.push_back({t, k});
      }
    }
    s.buckets.clear();
    for (const auto& [t, k] : s.probes) {
      const Table& tab = tables_data_[t];
      const Slot* slot = tab.find(k);
      if (slot == nullptr || slot->size == 0) continue;
      const std::uint32_t* ids = tab.pool.data() + slot->start;
      __builtin_prefetch(ids);
      s.buckets.push_back({ids, slot->size});
    }
    s.clear_seen();
    for (const auto& [ids, size] : s.buckets) {
      for (std::uint32_t j = 0; j < size; ++j) {
        const std::uint32_t id = ids[j];
        if (id >= id_limit) break;  // buckets are sorted
        std::uint64_t& w = seen[id >> 6];
        const std::uint64_t bit = std::uint64_t{1} << (id & 63U);
        if ((w & bit) != 0) continue;
        s.candidates.push_back(id);
        w |= bit;
      }
    }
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
  rows.stride = metric().row_words();
  in.get_vector(rows.words, count * rows.stride, what + " rows");
  for (const Segment& seg : metric().segments()) {
    if (seg.bits % 64 == 0) continue;
    const std::uint64_t pad = ~((std::uint64_t{1} << (seg.bits % 64)) - 1);
    const std::size_t w = seg.word + seg.words - 1;
    for (std::size_t i = 0; i < rows.rows(); ++i)
      if ((rows.row(i)[w] & pad) != 0) in.fail(what + ": row " + std::to_string(i) + " has padding bits set");
  }

  // The tables are rebuilt from the rows (ids in row order, as incremental adds made them).
  set_positions(positions);
  rows_ = std::move(rows);
  offsets_.assign(1, 0);
  image_of_.clear();
  image_of_.reserve(rows_.rows());
  for (std::size_t p = 0; p < images().size(); ++p) {
    offsets_.push_back(offsets_.back() + images()[p].descriptors);
    image_of_.resize(offsets_.back(), static_cast<std::uint32_t>(p));
  }
  insert_rows(0, rows_.rows());
}

}  // namespace

Method method() {
  Method m;
  m.name = "lsh";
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
      {"seed", Param::Type::integer, 0, 0, 9007199254740991.0, false, "seed of the sampled bit positions", {}, ""},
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

// What the hashing methods share (lsh: keys of sampled bits; mih: substrings): append-only hash tables
// from keys to sorted runs of row ids, and the packed rows with their images, on transparent huge
// pages.
//
// A BucketMap is an open-addressing hash map (linear probing, load factor <= 0.7) whose buckets are
// runs of u32 row ids in one pool. A bucket of size s owns bit_ceil(s) pool entries; when full it
// moves to the end of the pool with twice the room, and the pool is compacted when more than half of
// it is abandoned runs, so adding is amortised O(1) per id and never rebuilds the table. Ids are
// appended in increasing order, so every bucket is sorted and an id limit ends a bucket's scan. An
// occupancy bitset rejects most probed keys (empty buckets) without touching the slots.
#pragma once

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <new>
#include <string>
#include <vector>

#include <vpr/core/bits.hpp>
#include <vpr/core/error.hpp>
#include <vpr/search/index.hpp>
#include <vpr/search/payload.hpp>

#if defined(__linux__)
#include <sys/mman.h>
#endif

namespace vpr::search {

// Allocates blocks of 2 MiB or more 2 MiB-aligned and asks Linux for transparent huge pages before
// they are touched: queries access the rows, slots and pools at random, and with 4 KiB pages nearly
// every access of a large index also misses the TLB (about a quarter of lsh's query time at KITTI scale).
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

// The rows of a hashing method (formats/index.md sec. 4: the rows of every image, in table order, as
// bf stores them), packed at a fixed stride in one huge-page vector, with every row's image.
struct Rows {
  std::size_t stride = 0;
  HugeVector<std::uint64_t> words;
  std::vector<std::uint32_t> image_of;    // per row: its image position
  std::vector<std::uint64_t> offsets{0};  // image p's rows are [offsets[p], offsets[p + 1])

  std::size_t rows() const { return stride == 0 ? 0 : words.size() / stride; }
  const std::uint64_t* row(std::size_t r) const { return words.data() + r * stride; }
  const std::uint64_t* data() const { return words.data(); }
  // The rows' bytes, as bf counts them: the vectors grow by doubling, and the part of their capacity
  // beyond the size is never written, so it is not resident (it would count up to 2x what a loaded
  // index holds).
  std::uint64_t memory_bytes() const {
    return words.size() * sizeof(std::uint64_t) + image_of.size() * sizeof(std::uint32_t) +
           offsets.size() * sizeof(std::uint64_t);
  }

  // Appends the rows of the image at position `image` (Index::add_rows); `what` names the method.
  // Throws UsageError beyond 2^32 - 1 rows; on any failure nothing was appended.
  void append(std::uint32_t image, const BitMatrix& m, const char* what) {
    const std::size_t base = rows(), n = m.rows();
    if (base + n > std::numeric_limits<std::uint32_t>::max())
      throw UsageError(std::string(what) + ": an index holds at most 2^32 - 1 descriptors");
    if (m.stride_words() != stride) throw FormatError(std::string(what) + ": rows of another width than the layout's");
    words.insert(words.end(), m.data(), m.data() + n * stride);
    try {
      image_of.resize(base + n, image);
      offsets.push_back(base + n);
    } catch (...) {
      truncate(image);
      throw;
    }
  }
  // Drops the image at position `image` and every row of it and after it (an add rolled back).
  void truncate(std::uint32_t image) {
    const std::size_t base = image < offsets.size() ? offsets[image] : rows();
    offsets.resize(std::min<std::size_t>(offsets.size(), std::size_t{image} + 1));
    image_of.resize(std::min(image_of.size(), base));
    words.resize(std::min(words.size(), base * stride));
  }
  // Writes the row count (u64) and the rows.
  void save(PayloadWriter& out) const {
    out.put(static_cast<std::uint64_t>(rows()));
    out.write(words.data(), words.size() * sizeof(std::uint64_t));
  }
  // Reads `count` rows of the metric's layout (FormatError "<what>: row i has padding bits set" for a
  // padding bit that is set) and gives them to the images of `images` in order.
  void load(PayloadReader& in, const Metric& metric, std::uint64_t count, const std::vector<ImageInfo>& images,
            const std::string& what) {
    stride = metric.row_words();
    in.get_vector(words, count * stride, what + " rows");
    for (const Segment& seg : metric.segments()) {
      if (seg.bits % 64 == 0) continue;
      const std::uint64_t pad = ~((std::uint64_t{1} << (seg.bits % 64)) - 1);
      const std::size_t w = seg.word + seg.words - 1;
      for (std::size_t i = 0; i < rows(); ++i)
        if ((row(i)[w] & pad) != 0) in.fail(what + ": row " + std::to_string(i) + " has padding bits set");
    }
    offsets.assign(1, 0);
    image_of.clear();
    image_of.reserve(rows());
    for (std::size_t p = 0; p < images.size(); ++p) {
      offsets.push_back(offsets.back() + images[p].descriptors);
      image_of.resize(offsets.back(), static_cast<std::uint32_t>(p));
    }
  }
};

inline constexpr std::uint32_t kNoBucket = std::numeric_limits<std::uint32_t>::max();

// Occupancy filter of a hash table's keys: bit f(key) is set for every key present, f(key) = key
// when the filter has as many bits as a key, else a hash. Most probed buckets are empty; the filter
// (about 8 bits per key, at most 2^22 bits = 512 KiB, in cache) rejects them without touching the
// table. Sized for the number of keys, so a small table has a small filter.
struct KeyFilter {
  static constexpr std::size_t kFilterLog = 22;
  std::vector<std::uint64_t> words{0};
  unsigned log = 0;
  bool direct = false;  // f(key) = key

  // Empties the filter and sizes it for keys of `key_bits` bits in a table of `capacity` entries.
  void size_for(std::size_t key_bits, std::size_t capacity) {
    const std::size_t cap_log = capacity <= 1 ? 0 : std::bit_width(capacity - 1);
    log = static_cast<unsigned>(std::min<std::size_t>({key_bits, kFilterLog, cap_log + 3}));
    direct = log == key_bits;
    words.assign(std::max<std::size_t>(1, (std::size_t{1} << log) / 64), 0);
  }
  std::size_t bit(std::uint64_t key) const {
    if (direct) return static_cast<std::size_t>(key);
    return static_cast<std::size_t>((key * 0xD6E8FEB86659FD93ULL) >> (64 - log));
  }
  void set(std::uint64_t key) {
    const std::size_t b = bit(key);
    words[b >> 6] |= std::uint64_t{1} << (b & 63U);
  }
  bool maybe_has(std::uint64_t key) const {
    const std::size_t b = bit(key);
    return ((words[b >> 6] >> (b & 63U)) & 1U) != 0;
  }
  void prefetch(std::uint64_t key) const { __builtin_prefetch(words.data() + (bit(key) >> 6)); }
  std::uint64_t memory_bytes() const { return words.capacity() * sizeof(std::uint64_t); }
};

template <class Key>
struct BucketMap {
  struct Slot {
    Key key = 0;
    std::uint32_t start = kNoBucket;  // first pool entry of the bucket; kNoBucket = free slot
    std::uint32_t size = 0;           // ids in the bucket (0 only after an add was rolled back)
  };
  static constexpr std::size_t kFilterLog = 22;  // at most 2^22 filter bits (512 KiB)
  static std::uint32_t room(std::uint32_t size) { return size == 0 ? 1U : std::bit_ceil(size); }

  HugeVector<Slot> slots;  // power-of-two capacity
  unsigned log_capacity = 0;
  std::size_t used = 0;  // occupied slots
  HugeVector<std::uint32_t> pool;
  std::size_t live = 0;  // pool entries owned by buckets (the rest is abandoned)
  KeyFilter filter;      // every key that has a bucket; grows with the slots
  std::size_t key_bits = 1;

  BucketMap() : BucketMap(1) {}
  explicit BucketMap(std::size_t bits) : key_bits(bits) { size_filter(); }
  // Sizes the filter for the slots and sets the bit of every key that has a bucket.
  void size_filter() {
    filter.size_for(key_bits, std::size_t{1} << log_capacity);
    for (const Slot& s : slots)
      if (s.start != kNoBucket) filter.set(s.key);
  }
  bool maybe_has(Key key) const { return filter.maybe_has(key); }
  std::size_t home(Key key) const {
    return static_cast<std::size_t>((static_cast<std::uint64_t>(key) * 0x9E3779B97F4A7C15ULL) >> (64 - log_capacity));
  }
  const Slot* find(Key key) const {
    if (slots.empty()) return nullptr;
    const std::size_t mask = slots.size() - 1;
    for (std::size_t h = home(key);; h = (h + 1) & mask) {
      const Slot& s = slots[h];
      if (s.start == kNoBucket) return nullptr;
      if (s.key == key) return &s;
    }
  }
  Slot& find_or_claim(Key key) {
    const std::size_t mask = slots.size() - 1;
    for (std::size_t h = home(key);; h = (h + 1) & mask) {
      Slot& s = slots[h];
      if (s.start == kNoBucket || s.key == key) return s;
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
      if (s.start != kNoBucket) find_or_claim(s.key) = s;
    size_filter();
  }
  // Appends `id` (larger than every id already in the map) to the bucket of `key`. `what` names the
  // method for the error of a pool beyond 2^32 entries.
  void insert(Key key, std::uint32_t id, const char* what) {
    reserve_one();
    Slot& s = find_or_claim(key);
    if (s.start == kNoBucket || s.size == room(s.size)) {  // new bucket, or a full one: a run of twice the room
      const std::uint32_t need = s.start == kNoBucket ? 1U : 2 * room(s.size);
      if (pool.size() + need > kNoBucket)
        throw UsageError(std::string(what) + ": a hash table's bucket pool exceeds 2^32 entries");
      const auto at = static_cast<std::uint32_t>(pool.size());
      pool.resize(pool.size() + need);
      if (s.start == kNoBucket) {
        s.key = key;
        s.size = 0;
        ++used;
        filter.set(key);
      } else {
        std::copy_n(pool.data() + s.start, s.size, pool.data() + at);
        live -= room(s.size);
      }
      s.start = at;
      live += need;
    }
    pool[s.start + s.size++] = id;
  }
  // Drops the ids >= `from` (an add rolled back).
  void drop_from(std::uint32_t from) {
    for (Slot& s : slots)
      while (s.start != kNoBucket && s.size > 0 && pool[s.start + s.size - 1] >= from) --s.size;
  }
  // Drops the abandoned runs when they are more than half of the pool.
  void maybe_compact() {
    if (pool.size() <= 2 * live + 4096) return;
    HugeVector<std::uint32_t> fresh;
    fresh.reserve(live);
    for (Slot& s : slots) {
      if (s.start == kNoBucket) continue;
      const auto at = static_cast<std::uint32_t>(fresh.size());
      fresh.insert(fresh.end(), pool.begin() + s.start, pool.begin() + s.start + s.size);
      fresh.resize(fresh.size() + (room(s.size) - s.size));
      s.start = at;
    }
    pool.swap(fresh);
  }
  // Non-empty buckets, ids in them, the largest bucket.
  struct Counts {
    std::uint64_t buckets = 0, ids = 0, largest = 0;
  };
  Counts counts() const {
    Counts c;
    for (const Slot& s : slots) {
      if (s.start == kNoBucket || s.size == 0) continue;
      ++c.buckets;
      c.ids += s.size;
      c.largest = std::max<std::uint64_t>(c.largest, s.size);
    }
    return c;
  }
  std::uint64_t memory_bytes() const {
    return slots.capacity() * sizeof(Slot) + pool.capacity() * sizeof(std::uint32_t) + filter.memory_bytes();
  }
};

// A bucket found by a probe: its ids (sorted) and their count.
using Bucket = std::pair<const std::uint32_t*, std::uint32_t>;

// Appends to `out` every id below `limit` of `buckets` whose bit in `seen` (a bitset over the rows)
// is clear, and sets it: each row once however many buckets hold it. The caller clears the bits of
// `out` before the next query descriptor. An entry's id is its bits under `id_mask` (mih keeps other
// bits above the id, the same within a bucket, so the ids stay sorted).
inline void collect_new(const std::vector<Bucket>& buckets, std::uint64_t limit, std::uint64_t* seen,
                        std::vector<std::uint32_t>& out, std::uint32_t id_mask = ~std::uint32_t{0}) {
  for (const auto& [ids, size] : buckets)
    for (std::uint32_t j = 0; j < size; ++j) {
      const std::uint32_t id = ids[j] & id_mask;
      if (id >= limit) break;  // buckets are sorted
      std::uint64_t& w = seen[id >> 6];
      const std::uint64_t bit = std::uint64_t{1} << (id & 63U);
      if ((w & bit) != 0) continue;
      w |= bit;
      out.push_back(id);
    }
}

}  // namespace vpr::search

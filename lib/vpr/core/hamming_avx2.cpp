// "avx2" Hamming kernel: 256-bit XOR + nibble-table popcount (VPSHUFB), byte sums by VPSADBW.
//
// many_to_many works on a vertical layout: tiles of 8 database rows are transposed once (register
// T[w] holds word w of 4 rows, one row per 64-bit lane; two groups of 4, the even and the odd rows)
// and reused for every query of a block. A query word is broadcast to all lanes, XORed with T[w] and
// counted per byte, so each lane accumulates the distance of its own row and no horizontal reduction
// is needed; the byte counts of up to 31 words accumulate before one VPSADBW turns them into 64-bit
// sums. Tiles are grouped into ~8 KiB super-tiles that stay in L1 while every query of the block
// passes over them, and the next super-tile is prefetched meanwhile. (hamming_avx512.cpp has the same
// structure with 512-bit registers and VPOPCNTQ.)
//
// nearest runs the same loops but keeps running minima of keys distance << 16 | index instead of
// writing the distances, and skips the rest of a tile for a query when its distances over a prefix
// of the words are all above the limit (prefix pruning, see nearest_impl below); where keys do not fit
// (more than 65536 strings a side, or 1024 words and more) it folds blocks of many_to_many's output
// that stay in L2 (nearest_by_blocks) with AVX2 minima.
//
// Every function that may execute AVX2 instructions carries the target attribute below and lives in
// an anonymous namespace; nothing here is compiled with file-wide flags. The kernel also uses POPCNT
// (every AVX2 CPU has it; supported() checks both).
#include <vpr/core/hamming_kernels.hpp>

#if VPR_HAMMING_X86

// GCC 12 reports -W(maybe-)uninitialized inside the intrinsics headers (their _mm*_undefined_*()
// helpers initialise a variable from itself, GCC bug 105593) whenever such an intrinsic is inlined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>

#define VPR_TARGET_AVX2 __attribute__((target("avx2,popcnt")))
#define VPR_INLINE_AVX2 __attribute__((target("avx2,popcnt"), always_inline)) inline

namespace vpr::hamming::detail {

namespace {

constexpr std::size_t kTileRows = 8;     // rows per tile: two groups of 4 lanes
constexpr std::size_t kLocalWords = 32;  // the partial tile of strings up to 2048 bits is copied on the stack
constexpr std::size_t kFlushWords = 31;  // 31 words x at most 8 per byte < 256

struct Nibbles {
  __m256i lut;
  __m256i low;
};

VPR_INLINE_AVX2 Nibbles nibbles() {
  return {
      _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4),
      _mm256_set1_epi8(0x0F)};
}

// Per-byte popcount of x.
VPR_INLINE_AVX2 __m256i byte_counts(const Nibbles& nb, __m256i x) {
  const __m256i lo = _mm256_and_si256(x, nb.low);
  const __m256i hi = _mm256_and_si256(_mm256_srli_epi16(x, 4), nb.low);
  return _mm256_add_epi8(_mm256_shuffle_epi8(nb.lut, lo), _mm256_shuffle_epi8(nb.lut, hi));
}

// Words [0, count) of p, count in 1..4, zero above; never touches memory past p + count.
VPR_INLINE_AVX2 __m256i load_words4(const std::uint64_t* p, std::size_t count) {
  if (count >= 4) return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  const __m256i mask =
      _mm256_cmpgt_epi64(_mm256_set1_epi64x(static_cast<long long>(count)), _mm256_setr_epi64x(0, 1, 2, 3));
  return _mm256_maskload_epi64(reinterpret_cast<const long long*>(p), mask);
}

VPR_TARGET_AVX2 std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  if (words <= 8) {  // scalar POPCNT is faster than the nibble table for short strings
    std::uint64_t s = 0;
    for (std::size_t w = 0; w < words; ++w) s += static_cast<std::uint64_t>(__builtin_popcountll(a[w] ^ b[w]));
    return static_cast<std::uint32_t>(s);
  }
  const Nibbles nb = nibbles();
  const __m256i zero = _mm256_setzero_si256();
  __m256i total = zero;
  std::size_t w = 0;
  while (w + 4 <= words) {
    __m256i bytes = zero;
    for (std::size_t k = 0; k < kFlushWords / 4 && w + 4 <= words; ++k, w += 4)
      bytes = _mm256_add_epi8(
          bytes, byte_counts(nb, _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + w)),
                                                  _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + w)))));
    total = _mm256_add_epi64(total, _mm256_sad_epu8(bytes, zero));
  }
  std::uint64_t s = static_cast<std::uint64_t>(_mm256_extract_epi64(total, 0)) +
                    static_cast<std::uint64_t>(_mm256_extract_epi64(total, 1)) +
                    static_cast<std::uint64_t>(_mm256_extract_epi64(total, 2)) +
                    static_cast<std::uint64_t>(_mm256_extract_epi64(total, 3));
  for (; w < words; ++w) s += static_cast<std::uint64_t>(__builtin_popcountll(a[w] ^ b[w]));
  return static_cast<std::uint32_t>(s);
}

// Transposes words [w0, w0 + count) (count in 1..4) of 4 rows into t[w0 .. w0 + count): lane l of t[w]
// is word w of row base + l * lane_stride. Only t[w] with w < words is written.
VPR_INLINE_AVX2 void transpose_chunk(const std::uint64_t* base, std::size_t lane_stride, std::size_t w0,
                                     std::size_t count, std::size_t words, __m256i* t) {
  const std::uint64_t* p = base + w0;
  const __m256i x0 = load_words4(p, count);
  const __m256i x1 = load_words4(p + lane_stride, count);
  const __m256i x2 = load_words4(p + 2 * lane_stride, count);
  const __m256i x3 = load_words4(p + 3 * lane_stride, count);
  const __m256i lo01 = _mm256_unpacklo_epi64(x0, x1);  // [r0w0 r1w0 | r0w2 r1w2]
  const __m256i hi01 = _mm256_unpackhi_epi64(x0, x1);  // [r0w1 r1w1 | r0w3 r1w3]
  const __m256i lo23 = _mm256_unpacklo_epi64(x2, x3);
  const __m256i hi23 = _mm256_unpackhi_epi64(x2, x3);
  t[w0] = _mm256_permute2x128_si256(lo01, lo23, 0x20);
  if (w0 + 1 < words) t[w0 + 1] = _mm256_permute2x128_si256(hi01, hi23, 0x20);
  if (w0 + 2 < words) t[w0 + 2] = _mm256_permute2x128_si256(lo01, lo23, 0x31);
  if (w0 + 3 < words) t[w0 + 3] = _mm256_permute2x128_si256(hi01, hi23, 0x31);
}

VPR_INLINE_AVX2 void transpose_rows(const std::uint64_t* base, std::size_t lane_stride, std::size_t words, __m256i* t) {
  for (std::size_t w0 = 0; w0 < words; w0 += 4)
    transpose_chunk(base, lane_stride, w0, std::min<std::size_t>(4, words - w0), words, t);
}

// Whether the broadcast query words stay in registers across the tiles of a super-tile (16 ymm
// registers in all; wider strings broadcast each word from L1 where it is used).
constexpr bool hoist_query(std::size_t kW) { return kW != 0 && kW <= 4; }

// Broadcasts the query words into qv where hoist_query(kW) keeps them in registers across the tiles.
template <std::size_t kW>
VPR_INLINE_AVX2 void broadcast_query(const std::uint64_t* q, __m256i* qv) {
  if constexpr (hoist_query(kW))
    for (std::size_t w = 0; w < kW; ++w) qv[w] = _mm256_set1_epi64x(static_cast<long long>(q[w]));
}

// Adds the distances over words [from, to) from one query to the 8 rows of the transposed tile t
// (t[0, n): even rows, t[n, 2n): odd rows) to sa (the even rows, one per 64-bit lane) and sb (the odd
// rows). With hoist_query(kW) the query words come broadcast in qv, else they are broadcast from q.
template <std::size_t kW>
VPR_INLINE_AVX2 void tile_sums(const Nibbles& nb, const __m256i* t, const __m256i* qv, const std::uint64_t* q,
                               std::size_t n, std::size_t from, std::size_t to, __m256i& sa, __m256i& sb) {
  const __m256i zero = _mm256_setzero_si256();
  for (std::size_t w0 = from; w0 < to; w0 += kFlushWords) {
    const std::size_t w1 = std::min(to, w0 + kFlushWords);
    __m256i ba = zero;
    __m256i bb = zero;
#pragma GCC unroll 4
    for (std::size_t w = w0; w < w1; ++w) {
      const __m256i qw = hoist_query(kW) ? qv[w] : _mm256_set1_epi64x(static_cast<long long>(q[w]));
      ba = _mm256_add_epi8(ba, byte_counts(nb, _mm256_xor_si256(t[w], qw)));
      bb = _mm256_add_epi8(bb, byte_counts(nb, _mm256_xor_si256(t[n + w], qw)));
    }
    sa = _mm256_add_epi64(sa, _mm256_sad_epu8(ba, zero));
    sb = _mm256_add_epi64(sb, _mm256_sad_epu8(bb, zero));
  }
}

// The 8 distances of tile_sums as consecutive 32-bit values: lane 2k is row 2k (from sa), lane 2k+1
// row 2k+1 (from sb).
VPR_INLINE_AVX2 __m256i interleave_sums(__m256i sa, __m256i sb) {
  return _mm256_or_si256(sa, _mm256_slli_epi64(sb, 32));
}

// Distances from one query to the 8 rows of the transposed tile t, as 8 consecutive 32-bit values.
template <std::size_t kW>
VPR_INLINE_AVX2 __m256i tile_distances(const Nibbles& nb, const __m256i* t, const __m256i* qv, const std::uint64_t* q,
                                       std::size_t words) {
  const std::size_t n = kW != 0 ? kW : words;
  __m256i sa = _mm256_setzero_si256();
  __m256i sb = _mm256_setzero_si256();
  tile_sums<kW>(nb, t, qv, q, n, 0, n, sa, sb);
  return interleave_sums(sa, sb);
}

// Software prefetch of the next super-tile, spread over the queries of the block so that memory
// traffic overlaps the arithmetic (the hardware prefetcher stalls while the kernel computes on the
// current super-tile, and one burst of prefetches overflows the miss queues). part(k) covers the k-th
// of `parts` portions.
class SuperTilePrefetch {
 public:
  SuperTilePrefetch(const std::uint64_t* first, std::size_t count, std::size_t stride, std::size_t words,
                    std::size_t parts)
      : base_(reinterpret_cast<const char*>(first)),
        row_bytes_(words * sizeof(std::uint64_t)),
        stride_bytes_(stride * sizeof(std::uint64_t)),
        dense_(stride <= words + 8) {
    if (count == 0) return;
    // Dense: every 64-byte line of the whole range; else the lines of each row.
    units_ = dense_ ? ((count - 1) * stride_bytes_ + row_bytes_ + 63) / 64 : count;
    per_part_ = (units_ + parts - 1) / parts;
  }
  // Always inlined into the kernel: as a separate function GCC finds it free of side effects (a
  // prefetch has none it can see) and deletes the calls.
  VPR_INLINE_AVX2 void part(std::size_t k) const {
    const std::size_t u0 = k * per_part_;
    const std::size_t u1 = std::min(units_, u0 + per_part_);
    for (std::size_t u = u0; u < u1; ++u) {
      if (dense_) {
        _mm_prefetch(base_ + u * 64, _MM_HINT_T0);
      } else {
        const char* row = base_ + u * stride_bytes_;
        for (std::size_t b = 0; b < row_bytes_; b += 64) _mm_prefetch(row + b, _MM_HINT_T0);
        _mm_prefetch(row + row_bytes_ - 1, _MM_HINT_T0);
      }
    }
  }

 private:
  const char* base_;
  std::size_t row_bytes_;
  std::size_t stride_bytes_;
  bool dense_;
  std::size_t units_ = 0;
  std::size_t per_part_ = 0;
};

// Queries per pass over the rows: as many as fit in ~16 KiB (L1).
std::size_t query_block(std::size_t words) { return std::max<std::size_t>(16, 2048 / std::max<std::size_t>(words, 1)); }

constexpr std::size_t kSuperTileRegs = 256;            // 8 KiB of transposed rows per super-tile (L1-resident)
constexpr std::size_t kMaxGroup = kSuperTileRegs / 2;  // most tiles per super-tile (one-word strings)

// The rows go through super-tiles of up to kSuperTileRegs / (2 * words) tiles of 8 rows, transposed
// once into an L1 buffer and then used by every query of a block. The tile buffer is on the stack for
// strings up to kSuperTileRegs / 2 words, the zero-padded copy of a partial tile for strings up to
// kLocalWords words; longer strings use the heap.
template <std::size_t kW>
class SuperTile {
 public:
  VPR_INLINE_AVX2 explicit SuperTile(std::size_t words)
      : n_(kW != 0 ? kW : words), group_(std::max<std::size_t>(1, kSuperTileRegs / (2 * n_))) {
    if (2 * n_ > kSuperTileRegs) {
      // 2n registers of 4 words, plus slack to align to 32 bytes.
      std::size_t space = (2 * n_ * 4 + 4) * sizeof(std::uint64_t);
      heap_tiles_.reset(new std::uint64_t[2 * n_ * 4 + 4]);
      void* p = heap_tiles_.get();
      tiles_ = static_cast<__m256i*>(std::align(32, 2 * n_ * sizeof(__m256i), p, space));
    }
    if (n_ * kTileRows > sizeof local_tail_ / sizeof local_tail_[0]) {
      heap_tail_.reset(new std::uint64_t[kTileRows * n_]);
      tail_ = heap_tail_.get();
    }
  }
  SuperTile(const SuperTile&) = delete;
  SuperTile& operator=(const SuperTile&) = delete;

  // Rows per (full) super-tile.
  std::size_t rows() const { return group_ * kTileRows; }
  // Tile g of the last load() at tiles() + 2 * words * g: [0, words) the even rows, [words, 2 * words)
  // the odd rows. The buffer stays put, so the pointer is valid for every load().
  const __m256i* tiles() const { return tiles_; }

  // Transposes the `here` rows (at most rows()) from `first` on, `stride` words apart; a partial last
  // tile is padded with zero rows.
  VPR_INLINE_AVX2 void load(const std::uint64_t* first, std::size_t here, std::size_t stride) {
    // Locals, not members: vector stores may alias anything, so the members would be reloaded after
    // each of them, and n would not be the compile-time kW.
    const std::size_t n = kW != 0 ? kW : n_;
    __m256i* const tiles = tiles_;
    std::uint64_t* const tail = tail_;
    const std::size_t full = here / kTileRows;
    const std::size_t rest = here % kTileRows;
    for (std::size_t g = 0; g * kTileRows < here; ++g) {
      const std::uint64_t* base = first + g * kTileRows * stride;
      std::size_t s = stride;
      if (g == full) {  // the partial tile
        std::fill_n(tail, kTileRows * n, std::uint64_t{0});
        for (std::size_t r = 0; r < rest; ++r) std::memcpy(tail + r * n, base + r * stride, n * sizeof(std::uint64_t));
        base = tail;
        s = n;
      }
      __m256i* t = tiles + g * 2 * n;
      transpose_rows(base, 2 * s, n, t);
      transpose_rows(base + s, 2 * s, n, t + n);
    }
  }

 private:
  std::size_t n_;
  std::size_t group_;
  alignas(32) __m256i local_tiles_[kSuperTileRegs];
  std::unique_ptr<std::uint64_t[]> heap_tiles_;
  __m256i* tiles_ = local_tiles_;
  alignas(32) std::uint64_t local_tail_[kTileRows * (kW != 0 ? kW : kLocalWords)];
  std::unique_ptr<std::uint64_t[]> heap_tail_;
  std::uint64_t* tail_ = local_tail_;
};

// Each query of the block runs over all the tiles of the super-tile and writes one contiguous run of
// outputs.
template <std::size_t kW>
VPR_TARGET_AVX2 void many_to_many_impl(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                       const std::uint64_t* rows, std::size_t nr, std::size_t r_stride,
                                       std::size_t words, std::uint32_t* out) {
  const std::size_t n = kW != 0 ? kW : words;
  if (nq == 0 || nr == 0 || n == 0) {
    if (n == 0)
      for (std::size_t i = 0; i < nq; ++i) std::fill_n(out + i * nr, nr, 0U);
    return;
  }
  const Nibbles nb = nibbles();
  SuperTile<kW> super(n);
  const std::size_t super_rows = super.rows();
  const __m256i* tiles = super.tiles();

  const std::size_t block = query_block(n);
  for (std::size_t q0 = 0; q0 < nq; q0 += block) {
    const std::size_t q1 = std::min(nq, q0 + block);
    for (std::size_t j = 0; j < nr; j += super_rows) {
      const std::size_t here = std::min(super_rows, nr - j);
      const std::size_t full = here / kTileRows;
      const std::size_t rest = here % kTileRows;
      super.load(rows + j * r_stride, here, r_stride);
      const std::size_t next = j + super_rows < nr ? std::min(super_rows, nr - j - super_rows) : 0;
      const SuperTilePrefetch prefetch(next != 0 ? rows + (j + super_rows) * r_stride : rows, next, r_stride, n,
                                       q1 - q0);

      const __m256i rest_mask =
          _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(rest)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
      for (std::size_t i = q0; i < q1; ++i) {
        const std::uint64_t* q = queries + i * q_stride;
        prefetch.part(i - q0);
        __m256i qv[hoist_query(kW) ? kW : 1];
        broadcast_query<kW>(q, qv);
        std::uint32_t* o = out + i * nr + j;
        for (std::size_t g = 0; g < full; ++g)
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + g * kTileRows),
                              tile_distances<kW>(nb, tiles + g * 2 * n, qv, q, n));
        if (rest != 0)
          _mm256_maskstore_epi32(reinterpret_cast<int*>(o + full * kTileRows), rest_mask,
                                 tile_distances<kW>(nb, tiles + full * 2 * n, qv, q, n));
      }
    }
  }
}

VPR_TARGET_AVX2 void many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                  const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                                  std::uint32_t* out) {
  switch (words) {
    case 1:
      return many_to_many_impl<1>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 2:
      return many_to_many_impl<2>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 3:
      return many_to_many_impl<3>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 4:
      return many_to_many_impl<4>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 8:
      return many_to_many_impl<8>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    default:
      return many_to_many_impl<0>(queries, nq, q_stride, rows, nr, r_stride, words, out);
  }
}

VPR_TARGET_AVX2 void one_to_many(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
                                 std::size_t words, std::uint32_t* out) {
  many_to_many(q, 1, words, rows, n, stride, words, out);
}

// Index of the first v in d[0, n), which holds one.
VPR_INLINE_AVX2 std::size_t first_index(const std::uint32_t* d, std::size_t n, std::uint32_t v) {
  const __m256i vv = _mm256_set1_epi32(static_cast<int>(v));
  std::size_t j = 0;
  for (; j + 8 <= n; j += 8) {
    const __m256i eq = _mm256_cmpeq_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(d + j)), vv);
    const auto hit = static_cast<unsigned>(_mm256_movemask_ps(_mm256_castsi256_ps(eq)));
    if (hit != 0) return j + static_cast<std::size_t>(std::countr_zero(hit));
  }
  while (d[j] != v) ++j;
  return j;
}

// FoldFn on 8 distances per instruction (VPMINUD, VPBLENDVB): at 256 bits, fold_distances (built for
// the baseline instruction set) adds about two thirds of the time of many_to_many to nearest, this
// fold a quarter.
VPR_TARGET_AVX2 void fold(const std::uint32_t* d, std::size_t q0, std::size_t nq, std::size_t j0, std::size_t nr,
                          std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best, std::uint32_t* r_arg) {
  std::uint32_t* rb = r_best + j0;
  std::uint32_t* ra = r_arg + j0;
  for (std::size_t k = 0; k < nq; ++k) {
    const std::uint32_t* dk = d + k * nr;
    const auto i = static_cast<std::uint32_t>(q0 + k);
    const __m256i index = _mm256_set1_epi32(static_cast<int>(i));
    __m256i mv = _mm256_set1_epi32(-1);
    std::size_t j = 0;
    for (; j + 8 <= nr; j += 8) {
      const __m256i x = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(dk + j));
      const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(rb + j));
      const __m256i nb = _mm256_min_epu32(x, b);
      const __m256i keep = _mm256_cmpeq_epi32(nb, b);  // x >= b: the earlier query stays the row's nearest
      const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ra + j));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(rb + j), nb);
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(ra + j), _mm256_blendv_epi8(index, a, keep));
      mv = _mm256_min_epu32(mv, x);
    }
    __m128i h = _mm_min_epu32(_mm256_castsi256_si128(mv), _mm256_extracti128_si256(mv, 1));
    h = _mm_min_epu32(h, _mm_shuffle_epi32(h, 0x4E));
    h = _mm_min_epu32(h, _mm_shuffle_epi32(h, 0xB1));
    auto m = static_cast<std::uint32_t>(_mm_cvtsi128_si32(h));
    for (; j < nr; ++j) {
      const std::uint32_t x = dk[j];
      m = std::min(m, x);
      if (x < rb[j]) {
        rb[j] = x;
        ra[j] = i;
      }
    }
    if (m < q_best[i]) {
      q_best[i] = m;
      q_arg[i] = static_cast<std::uint32_t>(j0 + first_index(dk, nr, m));
    }
  }
}

// Fused nearest over 8-row tiles: keys distance << 16 | index, whose unsigned minimum is the smallest
// distance with the lowest index among its ties, kept
// per query over the tiles of a super-tile and per tile over the queries of the block; the distances
// are never written. Needs nq, nr <= kKeyed and 0 < 64 * words < kKeyed. With first != 0 (0 < first <
// words, limit < 64 * first; second 0 or first < second < words), a tile whose 8 prefix distances over
// `first` (then `second`) words are all above the limit is skipped for that query. This is exact: a
// distance over a prefix of the words is a lower bound of the whole distance.
constexpr std::size_t kKeyed = std::size_t{1} << 16;
constexpr std::uint32_t kNoKey = 0xFFFFFFFFU;

// Unsigned minimum of the 8 lanes.
VPR_INLINE_AVX2 std::uint32_t min_lane(__m256i v) {
  __m128i h = _mm_min_epu32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  h = _mm_min_epu32(h, _mm_shuffle_epi32(h, 0x4E));
  h = _mm_min_epu32(h, _mm_shuffle_epi32(h, 0xB1));
  return static_cast<std::uint32_t>(_mm_cvtsi128_si32(h));
}

// Whether any of the 8 distances of tile_sums is <= limit (limit1 = limit + 1 < 2^31 in every lane).
VPR_INLINE_AVX2 bool any_within(__m256i sa, __m256i sb, __m256i limit1) {
  return _mm256_movemask_epi8(_mm256_cmpgt_epi32(limit1, interleave_sums(sa, sb))) != 0;
}

template <std::size_t kW>
VPR_TARGET_AVX2 void nearest_impl(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                  const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                                  std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best,
                                  std::uint32_t* r_arg, std::uint32_t limit, std::size_t first, std::size_t second) {
  const std::size_t n = kW != 0 ? kW : words;
  std::fill_n(q_best, nq, kNoKey);
  std::fill_n(r_best, nr, kNoKey);
  const Nibbles nb = nibbles();
  SuperTile<kW> super(n);
  const std::size_t super_rows = super.rows();
  const __m256i* tiles = super.tiles();
  const __m256i none = _mm256_set1_epi32(-1);
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  // When pruning (then limit < 2^16): limit + 1, and the largest key whose distance is within the limit.
  const __m256i limit1 = _mm256_set1_epi32(static_cast<int>(std::min<std::uint32_t>(limit, 0xFFFFU) + 1));
  const __m256i within_key =
      _mm256_set1_epi32(static_cast<int>((std::min<std::uint32_t>(limit, 0xFFFFU) << 16) | 0xFFFFU));
  const bool prune = first != 0;
  // Per tile of the super-tile: the valid lanes, the row of each lane (all ones for the padding rows of
  // a partial tile, so that their keys never win), the smallest key over the queries of the block.
  alignas(32) __m256i valid[kMaxGroup];
  alignas(32) __m256i row_index[kMaxGroup];
  alignas(32) __m256i row_keys[kMaxGroup];

  const std::size_t block = query_block(n);
  for (std::size_t q0 = 0; q0 < nq; q0 += block) {
    const std::size_t q1 = std::min(nq, q0 + block);
    for (std::size_t j = 0; j < nr; j += super_rows) {
      const std::size_t here = std::min(super_rows, nr - j);
      const std::size_t count = (here + kTileRows - 1) / kTileRows;
      super.load(rows + j * r_stride, here, r_stride);
      for (std::size_t g = 0; g < count; ++g) {
        const auto in_tile = static_cast<int>(std::min(kTileRows, here - g * kTileRows));
        valid[g] = _mm256_cmpgt_epi32(_mm256_set1_epi32(in_tile), lanes);
        const __m256i index = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(j + g * kTileRows)), lanes);
        row_index[g] = _mm256_blendv_epi8(none, index, valid[g]);
        row_keys[g] = none;
      }

      const std::size_t next = j + super_rows < nr ? std::min(super_rows, nr - j - super_rows) : 0;
      const SuperTilePrefetch prefetch(next != 0 ? rows + (j + super_rows) * r_stride : rows, next, r_stride, n,
                                       q1 - q0);

      for (std::size_t i = q0; i < q1; ++i) {
        const std::uint64_t* q = queries + i * q_stride;
        prefetch.part(i - q0);
        __m256i qv[hoist_query(kW) ? kW : 1];
        broadcast_query<kW>(q, qv);
        const __m256i query_index = _mm256_set1_epi32(static_cast<int>(i));
        __m256i best = none;
        for (std::size_t g = 0; g < count; ++g) {
          const __m256i* t = tiles + g * 2 * n;
          __m256i dist;
          if (prune) {
            __m256i sa = _mm256_setzero_si256();
            __m256i sb = _mm256_setzero_si256();
            tile_sums<kW>(nb, t, qv, q, n, 0, first, sa, sb);
            if (!any_within(sa, sb, limit1)) continue;
            std::size_t w = first;
            if (second != 0) {
              tile_sums<kW>(nb, t, qv, q, n, first, second, sa, sb);
              if (!any_within(sa, sb, limit1)) continue;
              w = second;
            }
            tile_sums<kW>(nb, t, qv, q, n, w, n, sa, sb);
            dist = interleave_sums(sa, sb);
          } else {
            dist = tile_distances<kW>(nb, t, qv, q, n);
          }
          const __m256i d = _mm256_slli_epi32(dist, 16);
          row_keys[g] = _mm256_min_epu32(row_keys[g], _mm256_or_si256(d, query_index));
          best = _mm256_min_epu32(best, _mm256_or_si256(d, row_index[g]));
        }
        // Most queries have no key within the limit in a super-tile: skip the horizontal minimum then.
        if (prune && _mm256_movemask_epi8(_mm256_cmpeq_epi32(_mm256_min_epu32(best, within_key), best)) == 0) continue;
        q_best[i] = std::min(q_best[i], min_lane(best));
      }

      for (std::size_t g = 0; g < count; ++g) {
        int* r = reinterpret_cast<int*>(r_best + j + g * kTileRows);
        _mm256_maskstore_epi32(r, valid[g], _mm256_min_epu32(_mm256_maskload_epi32(r, valid[g]), row_keys[g]));
      }
    }
  }

  // Distances are below kKeyed, so a key's distance above the limit (kNoKey included, when limit <
  // 0xFFFF) is "no neighbour"; with limit >= 0xFFFF nothing was skipped and every key is real.
  const auto decode = [limit](std::uint32_t* best, std::uint32_t* arg, std::size_t count) {
    for (std::size_t x = 0; x < count; ++x) {
      const std::uint32_t key = best[x];
      const bool within = (key >> 16) <= limit;
      arg[x] = within ? key & (kKeyed - 1) : kNoKey;
      best[x] = within ? key >> 16 : kNoKey;
    }
  };
  decode(q_best, q_arg, nq);
  decode(r_best, r_arg, nr);
}

// Where keys do not fit, and for empty inputs or zero-word strings, the blocked path with the AVX2 fold.
VPR_TARGET_AVX2 void nearest(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                             const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                             std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best, std::uint32_t* r_arg,
                             std::uint32_t limit) {
  if (nq == 0 || nr == 0 || words == 0 || nq > kKeyed || nr > kKeyed || 64 * words >= kKeyed)
    return nearest_by_blocks(&many_to_many, &fold, queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg,
                             r_best, r_arg, limit);
  const std::size_t first = prefix_words(limit) < words ? prefix_words(limit) : 0;
  const std::size_t second = first != 0 ? second_prefix_words(first, words) : 0;
  switch (words) {
    case 1:
      return nearest_impl<1>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
    case 2:
      return nearest_impl<2>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
    case 3:
      return nearest_impl<3>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
    case 4:
      return nearest_impl<4>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
    case 8:
      return nearest_impl<8>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
    default:
      return nearest_impl<0>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit,
                             first, second);
  }
}

}  // namespace

const Kernel avx2_kernel{"avx2", &distance, &one_to_many, &many_to_many, &nearest};

}  // namespace vpr::hamming::detail

#pragma GCC diagnostic pop

#endif  // VPR_HAMMING_X86

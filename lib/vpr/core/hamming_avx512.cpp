// "avx512-vpopcntdq" Hamming kernel: 512-bit XOR + VPOPCNTQ. Needs AVX512F and AVX512_VPOPCNTDQ (no
// VL/BW, so it runs on every CPU that has VPOPCNTQ) and POPCNT (short single distances).
//
// many_to_many works on tiles of 16 database rows that are transposed once ("vertical" layout:
// register T[w] holds word w of 8 rows, one row per 64-bit lane) and then reused for every query of a
// block: per query and word, one XOR with the broadcast query word, one VPOPCNTQ and one add serve 8
// pairs, with no horizontal reduction. Two groups of 8 rows (the even and the odd rows of the tile)
// give two vectors of 64-bit sums whose low halves interleave into 16 consecutive 32-bit outputs.
// Tiles are grouped into ~8 KiB super-tiles that stay in L1 while every query of the block passes
// over them (see SuperTile), and the next super-tile is prefetched meanwhile.
//
// nearest runs the same loops but keeps, instead of writing the distances, running minima of keys
// distance << 16 | index (see nearest_impl); an unsigned minimum of keys breaks ties to the lowest
// index on its own. With a limit well below the typical distance it prunes: after a prefix of the
// words, a tile whose 16 partial distances to the query all exceed the limit is skipped for that query
// (one compare per group of 8 rows and one KORTESTW), which at 256 bits and limit 23 halves the time.
//
// Every function that may execute AVX-512 instructions carries the target attribute below and lives
// in an anonymous namespace; nothing here is compiled with file-wide flags.
#include <vpr/core/hamming_kernels.hpp>

#if VPR_HAMMING_X86

// GCC 12 reports -W(maybe-)uninitialized inside the intrinsics headers (their _mm*_undefined_*()
// helpers initialise a variable from itself, GCC bug 105593) whenever such an intrinsic is inlined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>

#define VPR_TARGET_AVX512 __attribute__((target("avx512f,avx512vpopcntdq,popcnt")))
#define VPR_INLINE_AVX512 __attribute__((target("avx512f,avx512vpopcntdq,popcnt"), always_inline)) inline

namespace vpr::hamming::detail {

namespace {

constexpr std::size_t kTileRows = 16;    // rows per tile: two groups of 8 lanes
constexpr std::size_t kLocalWords = 32;  // the partial tile of strings up to 2048 bits is copied on the stack

VPR_INLINE_AVX512 __mmask8 low_mask8(std::size_t count) {  // count in 1..8
  return static_cast<__mmask8>((1U << count) - 1U);
}

// Words [0, count) of p, count in 1..8, zero above; never touches memory past p + count.
VPR_INLINE_AVX512 __m512i load_words(const std::uint64_t* p, std::size_t count) {
  if (count >= 8) return _mm512_loadu_si512(p);
  return _mm512_maskz_loadu_epi64(low_mask8(count), p);
}

// Words [0, count) of p, count in 1..4, in a 256-bit register.
VPR_INLINE_AVX512 __m256i load_words4(const std::uint64_t* p, std::size_t count) {
  if (count >= 4) return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
  return _mm512_castsi512_si256(_mm512_maskz_loadu_epi64(low_mask8(count), p));
}

VPR_INLINE_AVX512 __m512i pair256(__m256i lo, __m256i hi) {
  return _mm512_inserti64x4(_mm512_castsi256_si512(lo), hi, 1);
}

VPR_TARGET_AVX512 std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  if (words <= 4) {  // scalar POPCNT has half the latency of a vector reduction here
    std::uint64_t s = 0;
    for (std::size_t w = 0; w < words; ++w) s += static_cast<std::uint64_t>(__builtin_popcountll(a[w] ^ b[w]));
    return static_cast<std::uint32_t>(s);
  }
  __m512i acc = _mm512_setzero_si512();
  std::size_t w = 0;
  for (; w + 8 <= words; w += 8)
    acc = _mm512_add_epi64(acc,
                           _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_loadu_si512(a + w), _mm512_loadu_si512(b + w))));
  if (w < words) {
    const __mmask8 m = low_mask8(words - w);
    acc = _mm512_add_epi64(acc, _mm512_popcnt_epi64(_mm512_xor_si512(_mm512_maskz_loadu_epi64(m, a + w),
                                                                     _mm512_maskz_loadu_epi64(m, b + w))));
  }
  return static_cast<std::uint32_t>(_mm512_reduce_add_epi64(acc));
}

// Transposes words [w0, w0 + count) (count in 1..8) of 8 rows into t[w0 .. w0 + count): lane l of
// t[w] is word w of row base + l * lane_stride. Only t[w] with w < words is written.
VPR_INLINE_AVX512 void transpose_chunk(const std::uint64_t* base, std::size_t lane_stride, std::size_t w0,
                                       std::size_t count, std::size_t words, __m512i* t) {
  const std::uint64_t* p = base + w0;
  if (count <= 4) {
    // Pairs of rows in one register: x0 = [r0 | r2], x1 = [r1 | r3], x2 = [r4 | r6], x3 = [r5 | r7], so
    // that the in-lane unpacks and the 128-bit shuffles below produce rows 0..7 in lane order.
    const __m512i x0 = pair256(load_words4(p, count), load_words4(p + 2 * lane_stride, count));
    const __m512i x1 = pair256(load_words4(p + lane_stride, count), load_words4(p + 3 * lane_stride, count));
    const __m512i x2 = pair256(load_words4(p + 4 * lane_stride, count), load_words4(p + 6 * lane_stride, count));
    const __m512i x3 = pair256(load_words4(p + 5 * lane_stride, count), load_words4(p + 7 * lane_stride, count));
    const __m512i lo01 = _mm512_unpacklo_epi64(x0, x1);  // [r0w0 r1w0 | r0w2 r1w2 | r2w0 r3w0 | r2w2 r3w2]
    const __m512i hi01 = _mm512_unpackhi_epi64(x0, x1);
    const __m512i lo23 = _mm512_unpacklo_epi64(x2, x3);
    const __m512i hi23 = _mm512_unpackhi_epi64(x2, x3);
    t[w0] = _mm512_shuffle_i64x2(lo01, lo23, 0x88);
    if (w0 + 1 < words) t[w0 + 1] = _mm512_shuffle_i64x2(hi01, hi23, 0x88);
    if (w0 + 2 < words) t[w0 + 2] = _mm512_shuffle_i64x2(lo01, lo23, 0xDD);
    if (w0 + 3 < words) t[w0 + 3] = _mm512_shuffle_i64x2(hi01, hi23, 0xDD);
    return;
  }
  // Full 8 x 8 transpose of 64-bit elements.
  __m512i x[8];
  for (std::size_t l = 0; l < 8; ++l) x[l] = load_words(p + l * lane_stride, count);
  // a[2k] = even words of rows 2k, 2k+1 (128-bit unit u holds word 2u of both); a[2k+1] = odd words.
  __m512i a[8];
  for (std::size_t k = 0; k < 4; ++k) {
    a[2 * k] = _mm512_unpacklo_epi64(x[2 * k], x[2 * k + 1]);
    a[2 * k + 1] = _mm512_unpackhi_epi64(x[2 * k], x[2 * k + 1]);
  }
  // For parity e: b0 = [w(0+e) r01, w(4+e) r01, w(0+e) r23, w(4+e) r23], b1 = same for words 2+e, 6+e,
  // b2, b3 = the same for rows 4..7.
  for (std::size_t e = 0; e < 2; ++e) {
    const __m512i b0 = _mm512_shuffle_i64x2(a[0 + e], a[2 + e], 0x88);
    const __m512i b1 = _mm512_shuffle_i64x2(a[0 + e], a[2 + e], 0xDD);
    const __m512i b2 = _mm512_shuffle_i64x2(a[4 + e], a[6 + e], 0x88);
    const __m512i b3 = _mm512_shuffle_i64x2(a[4 + e], a[6 + e], 0xDD);
    if (w0 + e < words) t[w0 + e] = _mm512_shuffle_i64x2(b0, b2, 0x88);
    if (w0 + 4 + e < words) t[w0 + 4 + e] = _mm512_shuffle_i64x2(b0, b2, 0xDD);
    if (w0 + 2 + e < words) t[w0 + 2 + e] = _mm512_shuffle_i64x2(b1, b3, 0x88);
    if (w0 + 6 + e < words) t[w0 + 6 + e] = _mm512_shuffle_i64x2(b1, b3, 0xDD);
  }
}

// Transposes all `words` words of the 8 rows base + l * lane_stride into t[0 .. words).
VPR_INLINE_AVX512 void transpose_rows(const std::uint64_t* base, std::size_t lane_stride, std::size_t words,
                                      __m512i* t) {
  for (std::size_t w0 = 0; w0 < words; w0 += 8)
    transpose_chunk(base, lane_stride, w0, std::min<std::size_t>(8, words - w0), words, t);
}

// Adds the distances over words [w0, w1) from one query to the 16 rows of the transposed tile t (t[0, n):
// even rows, t[n, 2n): odd rows) to sa (the even rows, one per 64-bit lane) and sb (the odd rows). With
// kW != 0 the query words come broadcast in qv (kept in registers across tiles), else they are
// broadcast from q here.
template <std::size_t kW>
VPR_INLINE_AVX512 void tile_sums(const __m512i* t, const __m512i* qv, const std::uint64_t* q, std::size_t n,
                                 std::size_t w0, std::size_t w1, __m512i& sa, __m512i& sb) {
#pragma GCC unroll 4
  for (std::size_t w = w0; w < w1; ++w) {
    const __m512i qw = kW != 0 ? qv[w] : _mm512_set1_epi64(static_cast<long long>(q[w]));
    sa = _mm512_add_epi64(sa, _mm512_popcnt_epi64(_mm512_xor_si512(t[w], qw)));
    sb = _mm512_add_epi64(sb, _mm512_popcnt_epi64(_mm512_xor_si512(t[n + w], qw)));
  }
}

// The 16 row distances of tile_sums as 16 consecutive 32-bit values. Sums are far below 2^32: dword 2k
// of the result (row 2k) is the low half of sa's lane k, dword 2k+1 (row 2k+1) the low half of sb's
// lane k; one VPERMT2D interleaves them.
VPR_INLINE_AVX512 __m512i interleave_sums(__m512i sa, __m512i sb) {
  return _mm512_permutex2var_epi32(sa, _mm512_setr_epi32(0, 16, 2, 18, 4, 20, 6, 22, 8, 24, 10, 26, 12, 28, 14, 30),
                                   sb);
}

// Distances from one query to the 16 rows of the transposed tile t (see tile_sums).
template <std::size_t kW>
VPR_INLINE_AVX512 __m512i tile_distances(const __m512i* t, const __m512i* qv, const std::uint64_t* q,
                                         std::size_t words) {
  const std::size_t n = kW != 0 ? kW : words;
  __m512i sa = _mm512_setzero_si512();
  __m512i sb = _mm512_setzero_si512();
  tile_sums<kW>(t, qv, q, n, 0, n, sa, sb);
  return interleave_sums(sa, sb);
}

// True if some 64-bit lane of sa or sb (partial sums of tile_sums) is <= the limit (broadcast to 32-bit
// lanes in lim): one compare per group of 8 rows and one KORTESTW. The sums are below 2^32, so the
// compares look at the low dwords only (mask 0x5555); they give 16-bit masks directly, where 8-bit
// masks of 64-bit compares would go through general registers to be widened (no AVX512DQ KORTESTB).
VPR_INLINE_AVX512 bool any_within(__m512i sa, __m512i sb, __m512i lim) {
  constexpr __mmask16 kLow = 0x5555;
  return _mm512_kortestz(_mm512_mask_cmple_epu32_mask(kLow, sa, lim), _mm512_mask_cmple_epu32_mask(kLow, sb, lim)) == 0;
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
  VPR_INLINE_AVX512 void part(std::size_t k) const {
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

constexpr std::size_t kSuperTileRegs = 128;            // 8 KiB of transposed rows per super-tile (L1-resident)
constexpr std::size_t kMaxGroup = kSuperTileRegs / 2;  // most tiles per super-tile (one-word strings)

VPR_INLINE_AVX512 __mmask16 low_mask16(std::size_t count) {  // count in 1..16
  return static_cast<__mmask16>((1U << count) - 1U);
}

// The rows of many_to_many and nearest go through super-tiles of up to kSuperTileRegs / (2 * words)
// tiles of 16 rows, transposed once into an L1 buffer and then used by every query of a block. The
// tile buffer is on the stack for strings up to kSuperTileRegs / 2 words, the zero-padded copy of a
// partial tile for strings up to kLocalWords words; longer strings use the heap.
template <std::size_t kW>
class SuperTile {
 public:
  VPR_INLINE_AVX512 explicit SuperTile(std::size_t words)
      : n_(kW != 0 ? kW : words), group_(std::max<std::size_t>(1, kSuperTileRegs / (2 * n_))) {
    if (2 * n_ > kSuperTileRegs) {
      // 2n registers of 8 words, plus slack to align to 64 bytes.
      std::size_t space = (2 * n_ * 8 + 8) * sizeof(std::uint64_t);
      heap_tiles_.reset(new std::uint64_t[2 * n_ * 8 + 8]);
      void* p = heap_tiles_.get();
      tiles_ = static_cast<__m512i*>(std::align(64, 2 * n_ * sizeof(__m512i), p, space));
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
  const __m512i* tiles() const { return tiles_; }

  // Transposes the `here` rows (at most rows()) from `first` on, `stride` words apart; a partial last
  // tile is padded with zero rows.
  VPR_INLINE_AVX512 void load(const std::uint64_t* first, std::size_t here, std::size_t stride) {
    // Locals, not members: __m512i stores may alias anything, so the members would be reloaded after
    // each of them, and n would not be the compile-time kW.
    const std::size_t n = kW != 0 ? kW : n_;
    __m512i* const tiles = tiles_;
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
      __m512i* t = tiles + g * 2 * n;
      transpose_rows(base, 2 * s, n, t);
      transpose_rows(base + s, 2 * s, n, t + n);
    }
  }

 private:
  std::size_t n_;
  std::size_t group_;
  alignas(64) __m512i local_tiles_[kSuperTileRegs];
  std::unique_ptr<std::uint64_t[]> heap_tiles_;
  __m512i* tiles_ = local_tiles_;
  alignas(64) std::uint64_t local_tail_[kTileRows * (kW != 0 ? kW : kLocalWords)];
  std::unique_ptr<std::uint64_t[]> heap_tail_;
  std::uint64_t* tail_ = local_tail_;
};

// Each query of the block runs over all the tiles of the super-tile and writes one contiguous run of
// outputs (short scattered writes to rows of `out` that are a power-of-two apart would thrash L1 sets).
template <std::size_t kW>
VPR_TARGET_AVX512 void many_to_many_impl(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                         const std::uint64_t* rows, std::size_t nr, std::size_t r_stride,
                                         std::size_t words, std::uint32_t* out) {
  const std::size_t n = kW != 0 ? kW : words;
  if (nq == 0 || nr == 0 || n == 0) {
    if (n == 0)
      for (std::size_t i = 0; i < nq; ++i) std::fill_n(out + i * nr, nr, 0U);
    return;
  }

  SuperTile<kW> super(n);
  const std::size_t super_rows = super.rows();
  const __m512i* tiles = super.tiles();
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

      const auto rest_mask = static_cast<__mmask16>((1U << rest) - 1U);
      for (std::size_t i = q0; i < q1; ++i) {
        const std::uint64_t* q = queries + i * q_stride;
        prefetch.part(i - q0);
        __m512i qv[kW != 0 ? kW : 1];
        if constexpr (kW != 0)
          for (std::size_t w = 0; w < kW; ++w) qv[w] = _mm512_set1_epi64(static_cast<long long>(q[w]));
        std::uint32_t* o = out + i * nr + j;
        for (std::size_t g = 0; g < full; ++g)
          _mm512_storeu_si512(o + g * kTileRows, tile_distances<kW>(tiles + g * 2 * n, qv, q, n));
        if (rest != 0)
          _mm512_mask_storeu_epi32(o + full * kTileRows, rest_mask, tile_distances<kW>(tiles + full * 2 * n, qv, q, n));
      }
    }
  }
}

VPR_TARGET_AVX512 void many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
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
    case 6:
      return many_to_many_impl<6>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 8:
      return many_to_many_impl<8>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    default:
      return many_to_many_impl<0>(queries, nq, q_stride, rows, nr, r_stride, words, out);
  }
}

VPR_TARGET_AVX512 void one_to_many(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
                                   std::size_t words, std::uint32_t* out) {
  many_to_many(q, 1, words, rows, n, stride, words, out);
}

// nearest packs a distance and an index into one key, distance << 16 | index, so that the unsigned
// minimum of keys is the smallest distance with the lowest index among its ties. Indices and
// distances must be below kKeyed; kNoKey (all ones) is above every real key.
constexpr std::size_t kKeyed = std::size_t{1} << 16;
constexpr std::uint32_t kNoKey = 0xFFFFFFFFU;

// Kernel::nearest for nq, nr <= kKeyed, 0 < 64 * words < kKeyed, in the loop structure of
// many_to_many_impl without its output: per query, a vector of keys over the tiles of the
// super-tile (16 lanes of distance << 16 | row), reduced horizontally once per super-tile; per tile,
// a vector of keys over the queries of the block (distance << 16 | query), folded into r_best once the
// block has passed over the super-tile. q_best and r_best hold keys until the end, where a key whose
// distance is above the limit becomes "no neighbour".
//
// With kFirst != 0 (pruning; 0 < kFirst < words, kFirst < kSecond < words or kSecond == 0, and limit <
// 64 * kFirst), the distances of a query to the 16 rows of a tile over the first kFirst words, lower
// bounds of the full distances, are compared with the limit (and again after kSecond words): if all
// 16 exceed it, the rest of the tile is skipped for that query, and neither the query's key minimum
// nor the tile's row keys see it. That is exact: every pair of the tile is above the limit, so it can
// neither be a minimum <= limit nor tie with one (the minima of the queries and rows whose nearest
// distance is <= limit, and their lowest indices, are unchanged), and a minimum that stays above the
// limit (or at kNoKey) is reported as no neighbour either way. The zero padding rows of a partial tile
// have all ones in the index field of their keys (they never win) and at worst prevent a skip. For the
// same reason the horizontal minimum of a query over a super-tile is skipped when none of its keys is
// within the limit.
//
// kFirst = kSecond = kDynamic (with kW = 0 only) takes the two prefixes from first_words and
// second_words (0: no second compare).
constexpr std::size_t kDynamic = ~std::size_t{0};

template <std::size_t kW, std::size_t kFirst, std::size_t kSecond>
VPR_TARGET_AVX512 void nearest_impl(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                    const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                                    std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best,
                                    std::uint32_t* r_arg, std::uint32_t limit, std::size_t first_words = kFirst,
                                    std::size_t second_words = kSecond) {
  static_assert(kW == 0 || (kFirst != kDynamic && kSecond != kDynamic), "dynamic prefixes need kW = 0");
  const std::size_t n = kW != 0 ? kW : words;
  const std::size_t first = kFirst == kDynamic ? first_words : kFirst;
  const std::size_t second = kSecond == kDynamic ? second_words : kSecond;
  std::fill_n(q_best, nq, kNoKey);
  std::fill_n(r_best, nr, kNoKey);

  SuperTile<kW> super(n);
  const std::size_t super_rows = super.rows();
  const __m512i* tiles = super.tiles();
  const __m512i none = _mm512_set1_epi32(-1);
  const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i lim = _mm512_set1_epi32(static_cast<int>(limit));
  // When pruning (then limit < 2^16), the keys whose distance is within the limit are those <= within_key.
  const __m512i within_key = _mm512_set1_epi32(static_cast<int>((limit << 16) | 0xFFFFU));
  constexpr bool kPrune = kFirst != 0;
  // Per tile of the super-tile: the row of each lane, all ones for the padding rows of a partial tile
  // (so that their keys never win); the smallest key over the queries of the block so far.
  alignas(64) __m512i row_index[kMaxGroup];
  alignas(64) __m512i row_keys[kMaxGroup];

  const std::size_t block = query_block(n);
  for (std::size_t q0 = 0; q0 < nq; q0 += block) {
    const std::size_t q1 = std::min(nq, q0 + block);
    for (std::size_t j = 0; j < nr; j += super_rows) {
      const std::size_t here = std::min(super_rows, nr - j);
      const std::size_t count = (here + kTileRows - 1) / kTileRows;
      super.load(rows + j * r_stride, here, r_stride);
      for (std::size_t g = 0; g < count; ++g) {
        const __mmask16 valid = low_mask16(std::min(kTileRows, here - g * kTileRows));
        row_index[g] =
            _mm512_mask_add_epi32(none, valid, _mm512_set1_epi32(static_cast<int>(j + g * kTileRows)), lanes);
        row_keys[g] = none;
      }

      const std::size_t next = j + super_rows < nr ? std::min(super_rows, nr - j - super_rows) : 0;
      const SuperTilePrefetch prefetch(next != 0 ? rows + (j + super_rows) * r_stride : rows, next, r_stride, n,
                                       q1 - q0);

      for (std::size_t i = q0; i < q1; ++i) {
        const std::uint64_t* q = queries + i * q_stride;
        prefetch.part(i - q0);
        __m512i qv[kW != 0 ? kW : 1];
        if constexpr (kW != 0)
          for (std::size_t w = 0; w < kW; ++w) qv[w] = _mm512_set1_epi64(static_cast<long long>(q[w]));
        const __m512i query_index = _mm512_set1_epi32(static_cast<int>(i));
        __m512i best = none;
        for (std::size_t g = 0; g < count; ++g) {
          const __m512i* t = tiles + g * 2 * n;
          __m512i dist;
          if constexpr (kPrune) {
            __m512i sa = _mm512_setzero_si512();
            __m512i sb = _mm512_setzero_si512();
            tile_sums<kW>(t, qv, q, n, 0, first, sa, sb);
            if (!any_within(sa, sb, lim)) continue;
            std::size_t w = first;
            if constexpr (kSecond != 0) {
              if (second != 0) {
                tile_sums<kW>(t, qv, q, n, first, second, sa, sb);
                if (!any_within(sa, sb, lim)) continue;
                w = second;
              }
            }
            tile_sums<kW>(t, qv, q, n, w, n, sa, sb);
            dist = interleave_sums(sa, sb);
          } else {
            dist = tile_distances<kW>(t, qv, q, n);
          }
          const __m512i d = _mm512_slli_epi32(dist, 16);
          row_keys[g] = _mm512_min_epu32(row_keys[g], _mm512_or_si512(d, query_index));
          best = _mm512_min_epu32(best, _mm512_or_si512(d, row_index[g]));
        }
        if constexpr (kPrune) {
          // Most queries have no key within the limit in a super-tile: skip the horizontal minimum then.
          if (_mm512_cmple_epu32_mask(best, within_key) == 0) continue;
        }
        q_best[i] = std::min(q_best[i], _mm512_reduce_min_epu32(best));
      }

      for (std::size_t g = 0; g < count; ++g) {
        const __mmask16 valid = low_mask16(std::min(kTileRows, here - g * kTileRows));
        std::uint32_t* r = r_best + j + g * kTileRows;
        _mm512_mask_storeu_epi32(r, valid, _mm512_min_epu32(_mm512_maskz_loadu_epi32(valid, r), row_keys[g]));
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

// prefix_words and second_prefix_words (hamming_kernels.hpp) choose the prefixes.
template <std::size_t kW, std::size_t kFirst>
VPR_TARGET_AVX512 void nearest_pruned(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                      const std::uint64_t* rows, std::size_t nr, std::size_t r_stride,
                                      std::size_t words, std::uint32_t* q_best, std::uint32_t* q_arg,
                                      std::uint32_t* r_best, std::uint32_t* r_arg, std::uint32_t limit) {
  constexpr std::size_t kSecond = second_prefix_words(kFirst, kW);
  return nearest_impl<kW, kFirst, kSecond>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best,
                                           r_arg, limit);
}

// Fixed widths have compiled-in prefixes of 2 to 4 words (their query words stay in registers); the
// other widths, and longer prefixes of the fixed ones, take the generic loop with run-time prefixes.
template <std::size_t kW>
VPR_TARGET_AVX512 void nearest_words(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                     const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                                     std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best,
                                     std::uint32_t* r_arg, std::uint32_t limit) {
  const std::size_t first = prefix_words(limit);
  if (first >= words)
    return nearest_impl<kW, 0, 0>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg,
                                  limit);
  if constexpr (kW > 2) {
    if (first == 2)
      return nearest_pruned<kW, 2>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg,
                                   limit);
  }
  if constexpr (kW > 3) {
    if (first == 3)
      return nearest_pruned<kW, 3>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg,
                                   limit);
  }
  if constexpr (kW > 4) {
    if (first == 4)
      return nearest_pruned<kW, 4>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg,
                                   limit);
  }
  return nearest_impl<0, kDynamic, kDynamic>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best,
                                             r_arg, limit, first, second_prefix_words(first, words));
}

// Where keys do not fit, and for empty inputs or zero-word strings, the portable blocked path.
VPR_TARGET_AVX512 void nearest(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                               const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                               std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best, std::uint32_t* r_arg,
                               std::uint32_t limit) {
  if (nq == 0 || nr == 0 || words == 0 || nq > kKeyed || nr > kKeyed || 64 * words >= kKeyed)
    return nearest_by_blocks(&many_to_many, &fold_distances, queries, nq, q_stride, rows, nr, r_stride, words, q_best,
                             q_arg, r_best, r_arg, limit);
  switch (words) {
    case 1:
      return nearest_words<1>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    case 2:
      return nearest_words<2>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    case 3:
      return nearest_words<3>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    case 4:
      return nearest_words<4>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    case 6:
      return nearest_words<6>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    case 8:
      return nearest_words<8>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
    default:
      return nearest_words<0>(queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg, r_best, r_arg, limit);
  }
}

}  // namespace

const Kernel avx512_vpopcntdq_kernel{"avx512-vpopcntdq", &distance, &one_to_many, &many_to_many, &nearest};

}  // namespace vpr::hamming::detail

#pragma GCC diagnostic pop

#endif  // VPR_HAMMING_X86

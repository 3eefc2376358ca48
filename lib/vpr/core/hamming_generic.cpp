// "generic" Hamming kernel: portable C++, no special instructions. On x86 it uses a SWAR popcount
// so that it runs on CPUs without POPCNT (the only case in which the dispatcher picks it).
#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>

#include <vpr/core/hamming_kernels.hpp>

namespace vpr::hamming::detail {

namespace {

inline std::uint64_t popcount64(std::uint64_t x) {
#if !VPR_HAMMING_X86 || defined(__POPCNT__)
  return static_cast<std::uint64_t>(std::popcount(x));
#else
  x = x - ((x >> 1) & 0x5555555555555555ULL);
  x = (x & 0x3333333333333333ULL) + ((x >> 2) & 0x3333333333333333ULL);
  x = (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0FULL;
  return (x * 0x0101010101010101ULL) >> 56;
#endif
}

std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  std::uint64_t s = 0;
  for (std::size_t w = 0; w < words; ++w) s += popcount64(a[w] ^ b[w]);
  return static_cast<std::uint32_t>(s);
}

void one_to_many(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
                 std::size_t words, std::uint32_t* out) {
  for (std::size_t j = 0; j < n; ++j) out[j] = distance(q, rows + j * stride, words);
}

// Queries per pass over the rows: as many as fit in ~16 KiB (L1), at least 4.
std::size_t query_block(std::size_t words) { return std::max<std::size_t>(4, 2048 / std::max<std::size_t>(words, 1)); }
// Rows per tile: ~8 KiB, so that a tile stays in L1 while every query group of the block passes over it.
std::size_t row_tile(std::size_t words) { return std::max<std::size_t>(16, 1024 / std::max<std::size_t>(words, 1)); }

// Same loop structure as the "popcnt" kernel: tiles of rows kept in L1, four queries per loaded row
// word, contiguous runs of outputs per query.
void many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
                  std::size_t nr, std::size_t r_stride, std::size_t words, std::uint32_t* out) {
  const std::size_t block = query_block(words);
  const std::size_t tile = row_tile(words);
  for (std::size_t q0 = 0; q0 < nq; q0 += block) {
    const std::size_t q1 = std::min(nq, q0 + block);
    for (std::size_t j0 = 0; j0 < nr; j0 += tile) {
      const std::size_t j1 = std::min(nr, j0 + tile);
      std::size_t i = q0;
      for (; i + 4 <= q1; i += 4) {
        const std::uint64_t* a = queries + i * q_stride;
        const std::uint64_t* b = a + q_stride;
        const std::uint64_t* c = b + q_stride;
        const std::uint64_t* d = c + q_stride;
        std::uint32_t* oa = out + i * nr;
        std::uint32_t* ob = oa + nr;
        std::uint32_t* oc = ob + nr;
        std::uint32_t* od = oc + nr;
        for (std::size_t j = j0; j < j1; ++j) {
          const std::uint64_t* r = rows + j * r_stride;
          std::uint64_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
          for (std::size_t w = 0; w < words; ++w) {
            const std::uint64_t x = r[w];
            s0 += popcount64(x ^ a[w]);
            s1 += popcount64(x ^ b[w]);
            s2 += popcount64(x ^ c[w]);
            s3 += popcount64(x ^ d[w]);
          }
          oa[j] = static_cast<std::uint32_t>(s0);
          ob[j] = static_cast<std::uint32_t>(s1);
          oc[j] = static_cast<std::uint32_t>(s2);
          od[j] = static_cast<std::uint32_t>(s3);
        }
      }
      for (; i < q1; ++i) {
        const std::uint64_t* q = queries + i * q_stride;
        std::uint32_t* o = out + i * nr;
        for (std::size_t j = j0; j < j1; ++j) o[j] = distance(q, rows + j * r_stride, words);
      }
    }
  }
}

void nearest(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
             std::size_t nr, std::size_t r_stride, std::size_t words, std::uint32_t* q_best, std::uint32_t* q_arg,
             std::uint32_t* r_best, std::uint32_t* r_arg, std::uint32_t limit) {
  nearest_by_blocks(&many_to_many, &fold_distances, queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg,
                    r_best, r_arg, limit);
}

}  // namespace

const Kernel generic_kernel{"generic", &distance, &one_to_many, &many_to_many, &nearest};

}  // namespace vpr::hamming::detail

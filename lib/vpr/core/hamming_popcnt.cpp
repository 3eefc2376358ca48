// "popcnt" Hamming kernel: scalar 64-bit XOR + hardware POPCNT.
//
// Every function that may execute POPCNT carries __attribute__((target("popcnt"))) and lives in an
// anonymous namespace; nothing here is compiled with file-wide flags.
#include <vpr/core/hamming_kernels.hpp>

#if VPR_HAMMING_X86

#include <algorithm>
#include <cstddef>
#include <cstdint>

#define VPR_TARGET_POPCNT __attribute__((target("popcnt")))

namespace vpr::hamming::detail {

namespace {

VPR_TARGET_POPCNT inline std::uint64_t pc(std::uint64_t x) {
  return static_cast<std::uint64_t>(__builtin_popcountll(x));
}

// kW != 0: the width in words is the compile-time constant kW (loops fully unrolled).
template <std::size_t kW>
VPR_TARGET_POPCNT inline std::uint32_t dist_impl(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  const std::size_t n = kW != 0 ? kW : words;
  // Two accumulators so that long strings are not one long dependency chain.
  std::uint64_t s0 = 0, s1 = 0;
  std::size_t w = 0;
  for (; w + 2 <= n; w += 2) {
    s0 += pc(a[w] ^ b[w]);
    s1 += pc(a[w + 1] ^ b[w + 1]);
  }
  if (w < n) s0 += pc(a[w] ^ b[w]);
  return static_cast<std::uint32_t>(s0 + s1);
}

VPR_TARGET_POPCNT std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  return dist_impl<0>(a, b, words);
}

template <std::size_t kW>
VPR_TARGET_POPCNT void one_to_many_impl(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n,
                                        std::size_t stride, std::size_t words, std::uint32_t* out) {
  for (std::size_t j = 0; j < n; ++j) out[j] = dist_impl<kW>(q, rows + j * stride, words);
}

VPR_TARGET_POPCNT void one_to_many(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
                                   std::size_t words, std::uint32_t* out) {
  switch (words) {
    case 1:
      return one_to_many_impl<1>(q, rows, n, stride, words, out);
    case 2:
      return one_to_many_impl<2>(q, rows, n, stride, words, out);
    case 4:
      return one_to_many_impl<4>(q, rows, n, stride, words, out);
    case 8:
      return one_to_many_impl<8>(q, rows, n, stride, words, out);
    default:
      return one_to_many_impl<0>(q, rows, n, stride, words, out);
  }
}

// Queries per pass over the rows: as many as fit in ~16 KiB (L1), at least 4.
std::size_t query_block(std::size_t words) { return std::max<std::size_t>(4, 2048 / std::max<std::size_t>(words, 1)); }
// Rows per tile: ~8 KiB, so that a tile stays in L1 while every query group of the block passes over it.
std::size_t row_tile(std::size_t words) { return std::max<std::size_t>(16, 1024 / std::max<std::size_t>(words, 1)); }

// Each row is read from memory once per block of queries; within a tile of rows (kept in L1), four
// queries at a time reuse every loaded row word, and each query's outputs are written as one
// contiguous run (short scattered writes to rows of `out` a power-of-two apart would thrash L1 sets).
template <std::size_t kW>
VPR_TARGET_POPCNT void many_to_many_impl(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                         const std::uint64_t* rows, std::size_t nr, std::size_t r_stride,
                                         std::size_t words, std::uint32_t* out) {
  const std::size_t n = kW != 0 ? kW : words;
  const std::size_t block = query_block(n);
  const std::size_t tile = row_tile(n);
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
          for (std::size_t w = 0; w < n; ++w) {
            const std::uint64_t x = r[w];
            s0 += pc(x ^ a[w]);
            s1 += pc(x ^ b[w]);
            s2 += pc(x ^ c[w]);
            s3 += pc(x ^ d[w]);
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
        for (std::size_t j = j0; j < j1; ++j) o[j] = dist_impl<kW>(q, rows + j * r_stride, n);
      }
    }
  }
}

VPR_TARGET_POPCNT void many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride,
                                    const std::uint64_t* rows, std::size_t nr, std::size_t r_stride, std::size_t words,
                                    std::uint32_t* out) {
  switch (words) {
    case 1:
      return many_to_many_impl<1>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 2:
      return many_to_many_impl<2>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 4:
      return many_to_many_impl<4>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    case 8:
      return many_to_many_impl<8>(queries, nq, q_stride, rows, nr, r_stride, words, out);
    default:
      return many_to_many_impl<0>(queries, nq, q_stride, rows, nr, r_stride, words, out);
  }
}

void nearest(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
             std::size_t nr, std::size_t r_stride, std::size_t words, std::uint32_t* q_best, std::uint32_t* q_arg,
             std::uint32_t* r_best, std::uint32_t* r_arg, std::uint32_t limit) {
  nearest_by_blocks(&many_to_many, &fold_distances, queries, nq, q_stride, rows, nr, r_stride, words, q_best, q_arg,
                    r_best, r_arg, limit);
}

}  // namespace

const Kernel popcnt_kernel{"popcnt", &distance, &one_to_many, &many_to_many, &nearest};

}  // namespace vpr::hamming::detail

#endif  // VPR_HAMMING_X86

// Hamming distance kernels with runtime dispatch.
//
// The kernels are compiled for several instruction sets in one binary (never -march=native) and the
// best one the CPU supports is chosen at run time:
//   "generic"           portable C++ (software popcount); only used when the CPU lacks POPCNT
//   "popcnt"            scalar 64-bit XOR + hardware POPCNT
//   "avx2"              256-bit XOR + nibble-table popcount (vpshufb/vpsadbw)
//   "avx512-vpopcntdq"  512-bit XOR + VPOPCNTQ, masked loads for widths that are not 512-bit multiples
// The environment variable VPR_HAMMING_KERNEL=<name> forces a kernel (benchmarks, tests); asking for
// one the CPU cannot run is an error.
//
// Strings are packed as in <vpr/core/bits.hpp>: `words` 64-bit words, padding bits zero.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>

namespace vpr::hamming {

struct Kernel {
  const char* name;
  // Hamming distance between two strings of `words` words.
  std::uint32_t (*distance)(const std::uint64_t* a, const std::uint64_t* b, std::size_t words);
  // out[j] = distance(q, rows + j * stride) for j < n.
  void (*one_to_many)(const std::uint64_t* q, const std::uint64_t* rows, std::size_t n, std::size_t stride,
                      std::size_t words, std::uint32_t* out);
  // out[i * nr + j] = distance(queries + i * q_stride, rows + j * r_stride): the queries are tiled so that
  // one pass over `rows` serves several queries held in registers.
  void (*many_to_many)(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
                       std::size_t nr, std::size_t r_stride, std::size_t words, std::uint32_t* out);
  // Nearest neighbours in both directions, ties to the lowest index. For i < nq:
  // q_best[i] = min over j < nr of distance(queries + i*q_stride, rows + j*r_stride), q_arg[i] = the lowest j
  // attaining it; for j < nr: r_best[j] = min over i, r_arg[j] = the lowest i attaining it.
  // With nr == 0 every q_best/q_arg is UINT32_MAX; with nq == 0 every r_best/r_arg is UINT32_MAX.
  // Distances above `limit` count as no neighbour: when no distance of query i is <= limit, q_best[i] =
  // q_arg[i] = UINT32_MAX, and likewise for rows; otherwise the outputs are exactly those of the
  // unlimited search. limit = UINT32_MAX gives the plain mutual nearest neighbours. Kernels may skip
  // work for pairs they can prove to be above the limit.
  void (*nearest)(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
                  std::size_t nr, std::size_t r_stride, std::size_t words, std::uint32_t* q_best, std::uint32_t* q_arg,
                  std::uint32_t* r_best, std::uint32_t* r_arg, std::uint32_t limit);
};

// Every kernel compiled into this binary, lowest level first (whether or not this CPU supports it).
std::span<const Kernel* const> compiled();
// True if this CPU can run the kernel.
bool supported(const Kernel& kernel);
// The highest-level kernel this CPU supports.
const Kernel& best();
// The kernel in use: VPR_HAMMING_KERNEL if set, else best(). Throws UsageError for a bad variable.
const Kernel& active();
// Makes `name` the active kernel for this process. Throws UsageError if unknown or unsupported.
void select(std::string_view name);
// The kernel named `name`; throws UsageError if unknown.
const Kernel& by_name(std::string_view name);
// CPU features relevant to the kernels, e.g. "popcnt avx2 avx512f avx512bw avx512vpopcntdq".
std::string cpu_features();

// Reference implementation (bit by bit) for tests.
std::uint32_t naive_distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words);

inline std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  return active().distance(a, b, words);
}

}  // namespace vpr::hamming

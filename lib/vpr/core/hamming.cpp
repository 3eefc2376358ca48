// Runtime dispatch between the Hamming kernels (see hamming.hpp).
#include <vpr/core/hamming.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdlib>
#include <limits>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming_kernels.hpp>

namespace vpr::hamming {

namespace {

// Lowest level first.
constexpr std::array<const Kernel*, 1 + 3 * VPR_HAMMING_X86> kCompiled {
  &detail::generic_kernel,
#if VPR_HAMMING_X86
      &detail::popcnt_kernel, &detail::avx2_kernel, &detail::avx512_vpopcntdq_kernel,
#endif
};

struct CpuFeatures {
  bool popcnt = false;
  bool avx2 = false;
  bool avx512f = false;
  bool avx512bw = false;
  bool avx512vpopcntdq = false;
};

const CpuFeatures& cpu() {
  static const CpuFeatures features = [] {
    CpuFeatures f;
#if VPR_HAMMING_X86
    // __builtin_cpu_supports also checks that the OS saves the AVX / AVX-512 register state (XCR0).
    __builtin_cpu_init();
    f.popcnt = __builtin_cpu_supports("popcnt") != 0;
    f.avx2 = __builtin_cpu_supports("avx2") != 0;
    f.avx512f = __builtin_cpu_supports("avx512f") != 0;
    f.avx512bw = __builtin_cpu_supports("avx512bw") != 0;
    f.avx512vpopcntdq = __builtin_cpu_supports("avx512vpopcntdq") != 0;
#endif
    return f;
  }();
  return features;
}

std::string available_names() {
  std::string names;
  for (const Kernel* k : kCompiled) {
    if (!names.empty()) names += ", ";
    names += k->name;
  }
  return names;
}

const Kernel* find(std::string_view name) {
  for (const Kernel* k : kCompiled)
    if (name == k->name) return k;
  return nullptr;
}

// Set by select(); null until then.
std::atomic<const Kernel*> g_selected{nullptr};

}  // namespace

std::span<const Kernel* const> compiled() { return kCompiled; }

bool supported(const Kernel& kernel) {
  const CpuFeatures& f = cpu();
  const Kernel* k = &kernel;
  // A copy of one of our kernels counts as that kernel.
  if (const Kernel* same = find(kernel.name ? kernel.name : ""); same != nullptr && same->distance == kernel.distance)
    k = same;
  if (k == &detail::generic_kernel) return true;
#if VPR_HAMMING_X86
  if (k == &detail::popcnt_kernel) return f.popcnt;
  if (k == &detail::avx2_kernel) return f.avx2 && f.popcnt;
  if (k == &detail::avx512_vpopcntdq_kernel) return f.avx512f && f.avx512vpopcntdq && f.popcnt;
#endif
  static_cast<void>(f);
  return false;
}

const Kernel& best() {
  static const Kernel* const chosen = [] {
    const Kernel* b = &detail::generic_kernel;
    for (const Kernel* k : kCompiled)
      if (supported(*k)) b = k;
    return b;
  }();
  return *chosen;
}

const Kernel& by_name(std::string_view name) {
  if (const Kernel* k = find(name)) return *k;
  throw UsageError("unknown Hamming kernel '" + std::string(name) + "' (compiled kernels: " + available_names() + ")");
}

void select(std::string_view name) {
  const Kernel& k = by_name(name);
  if (!supported(k))
    throw UsageError("Hamming kernel '" + std::string(name) +
                     "' is not supported by this CPU (CPU features: " + cpu_features() + ")");
  g_selected.store(&k, std::memory_order_release);
}

const Kernel& active() {
  if (const Kernel* k = g_selected.load(std::memory_order_acquire)) return *k;
  // Thread-safe one-time initialisation; if it throws, the next call tries again (and throws again).
  static const Kernel& from_env = detail::kernel_from_env_value(std::getenv("VPR_HAMMING_KERNEL"));
  return from_env;
}

std::string cpu_features() {
  const CpuFeatures& f = cpu();
  std::string s;
  auto add = [&s](bool present, const char* name) {
    if (!present) return;
    if (!s.empty()) s += ' ';
    s += name;
  };
  add(f.popcnt, "popcnt");
  add(f.avx2, "avx2");
  add(f.avx512f, "avx512f");
  add(f.avx512bw, "avx512bw");
  add(f.avx512vpopcntdq, "avx512vpopcntdq");
  return s;
}

std::uint32_t naive_distance(const std::uint64_t* a, const std::uint64_t* b, std::size_t words) {
  std::uint32_t d = 0;
  for (std::size_t w = 0; w < words; ++w)
    for (unsigned bit = 0; bit < 64; ++bit) d += static_cast<std::uint32_t>(((a[w] ^ b[w]) >> bit) & 1U);
  return d;
}

namespace detail {

namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();
// Distances per block of nearest_by_blocks: 256 KiB, so that they are still in L2 when the fold
// reads them back.
constexpr std::size_t kBlockEntries = std::size_t{1} << 16;
// Rows per chunk: at least 32 queries per block, over which many_to_many amortises the transposition
// of the chunk.
constexpr std::size_t kChunkRows = kBlockEntries / 32;

// Lanes of the query minimum in fold_distances, independent minima that GCC keeps in vector registers:
// one running minimum is a loop-carried chain of emulated unsigned minima (SSE2 has no PMINUD) that
// made the whole fold 1.6 times slower.
constexpr std::size_t kFoldLanes = 8;

}  // namespace

void fold_distances(const std::uint32_t* d, std::size_t q0, std::size_t nq, std::size_t j0, std::size_t nr,
                    std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best, std::uint32_t* r_arg) {
  std::uint32_t* __restrict rb = r_best + j0;
  std::uint32_t* __restrict ra = r_arg + j0;
  for (std::size_t k = 0; k < nq; ++k) {
    const std::uint32_t* __restrict dk = d + k * nr;
    const auto i = static_cast<std::uint32_t>(q0 + k);
    // Branch-free so that it vectorises: the row minima improve unpredictably; the query minimum is
    // located afterwards, only if it improved.
    std::uint32_t lane_min[kFoldLanes];
    std::fill_n(lane_min, kFoldLanes, kNone);
    std::size_t j = 0;
    for (; j + kFoldLanes <= nr; j += kFoldLanes)
      for (std::size_t t = 0; t < kFoldLanes; ++t) {
        const std::uint32_t x = dk[j + t];
        lane_min[t] = std::min(lane_min[t], x);
        const bool less = x < rb[j + t];
        rb[j + t] = less ? x : rb[j + t];
        ra[j + t] = less ? i : ra[j + t];
      }
    std::uint32_t m = *std::min_element(lane_min, lane_min + kFoldLanes);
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
      q_arg[i] = static_cast<std::uint32_t>(j0 + static_cast<std::size_t>(std::find(dk, dk + nr, m) - dk));
    }
  }
}

void nearest_by_blocks(ManyToManyFn many_to_many, FoldFn fold, const std::uint64_t* queries, std::size_t nq,
                       std::size_t q_stride, const std::uint64_t* rows, std::size_t nr, std::size_t r_stride,
                       std::size_t words, std::uint32_t* q_best, std::uint32_t* q_arg, std::uint32_t* r_best,
                       std::uint32_t* r_arg, std::uint32_t limit) {
  std::fill_n(q_best, nq, kNone);
  std::fill_n(q_arg, nq, kNone);
  std::fill_n(r_best, nr, kNone);
  std::fill_n(r_arg, nr, kNone);
  if (nq == 0 || nr == 0) return;
  const std::size_t chunk = std::min(nr, kChunkRows);
  const std::size_t block = std::clamp<std::size_t>(kBlockEntries / chunk, 1, nq);
  // Per thread and kept between calls: the search calls this once per database image.
  thread_local std::vector<std::uint32_t> buffer;
  if (buffer.size() < block * chunk) buffer.resize(block * chunk);
  std::uint32_t* d = buffer.data();
  for (std::size_t q0 = 0; q0 < nq; q0 += block) {
    const std::size_t qn = std::min(block, nq - q0);
    for (std::size_t j0 = 0; j0 < nr; j0 += chunk) {
      const std::size_t c = std::min(chunk, nr - j0);
      many_to_many(queries + q0 * q_stride, qn, q_stride, rows + j0 * r_stride, c, r_stride, words, d);
      fold(d, q0, qn, j0, c, q_best, q_arg, r_best, r_arg);
    }
  }
  // A minimum above the limit means that every distance of that query (row) is above it.
  if (limit == kNone) return;
  const auto cut = [limit](std::uint32_t* best, std::uint32_t* arg, std::size_t n) {
    for (std::size_t x = 0; x < n; ++x)
      if (best[x] > limit) best[x] = arg[x] = kNone;
  };
  cut(q_best, q_arg, nq);
  cut(r_best, r_arg, nr);
}

const Kernel& kernel_from_env_value(const char* value) {
  if (value == nullptr || *value == '\0') return best();
  const std::string_view name(value);
  const Kernel* k = find(name);
  if (k == nullptr)
    throw UsageError("VPR_HAMMING_KERNEL=" + std::string(name) +
                     ": unknown Hamming kernel (compiled kernels: " + available_names() + ")");
  if (!supported(*k))
    throw UsageError("VPR_HAMMING_KERNEL=" + std::string(name) +
                     ": this CPU cannot run that Hamming kernel (CPU features: " + cpu_features() + ")");
  return *k;
}

}  // namespace detail

}  // namespace vpr::hamming

// Hamming kernels: every compiled kernel this CPU supports against the bit-by-bit reference, and the
// dispatcher (names, selection, VPR_HAMMING_KERNEL).
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#include <unistd.h>
#endif

#include <vpr/core/bits.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/core/hamming_kernels.hpp>

namespace {

namespace hm = vpr::hamming;
using Words = std::vector<std::uint64_t>;
using AlignedWords = std::vector<std::uint64_t, vpr::AlignedAllocator<std::uint64_t>>;

std::uint64_t last_word_mask(std::size_t bits) {
  const std::size_t r = bits % 64;
  return r == 0 ? ~std::uint64_t{0} : (std::uint64_t{1} << r) - 1;
}

// `count` strings of `bits` bits (padding zero): mostly random with varying bit density, plus
// all-zeros, all-ones and exact copies of earlier strings.
std::vector<Words> make_strings(std::size_t bits, std::size_t count, std::mt19937_64& rng) {
  const std::size_t words = vpr::words_for(bits);
  std::vector<Words> s(count, Words(words, 0));
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t kind = i % 11;
    for (std::size_t w = 0; w < words; ++w) {
      if (kind == 3) {
        s[i][w] = 0;
      } else if (kind == 5) {
        s[i][w] = ~std::uint64_t{0};
      } else if (kind == 7) {
        s[i][w] = rng() & rng() & rng();  // sparse
      } else if (kind == 9) {
        s[i][w] = rng() | rng();  // dense
      } else {
        s[i][w] = rng();
      }
    }
    if (kind == 10 && i >= 4) s[i] = s[i - 4];
    s[i][words - 1] &= last_word_mask(bits);
  }
  return s;
}

// Strings laid out with `stride` words per row, starting `offset` words after a 64-byte boundary.
struct Layout {
  AlignedWords storage;
  const std::uint64_t* data = nullptr;
};

Layout lay_out(const std::vector<Words>& s, std::size_t n, std::size_t stride, std::size_t offset) {
  Layout l;
  const std::size_t words = s.empty() ? 0 : s[0].size();
  l.storage.assign(offset + n * stride + 1, 0xA5A5A5A5A5A5A5A5ULL);  // garbage between rows and after
  for (std::size_t r = 0; r < n; ++r)
    std::copy(s[r].begin(), s[r].begin() + static_cast<std::ptrdiff_t>(words),
              l.storage.begin() + static_cast<std::ptrdiff_t>(offset + r * stride));
  l.data = l.storage.data() + offset;
  return l;
}

constexpr std::uint32_t kSentinel = 0xDEADBEEFU;

// Compares got[i * nr + j] with ref[i][j]; returns a description of the first difference, if any, and
// checks the sentinel after the last element.
std::string compare(const std::vector<std::uint32_t>& got, const std::vector<std::vector<std::uint32_t>>& ref,
                    std::size_t nq, std::size_t nr) {
  for (std::size_t i = 0; i < nq; ++i)
    for (std::size_t j = 0; j < nr; ++j)
      if (got[i * nr + j] != ref[i][j]) {
        std::ostringstream m;
        m << "query " << i << " row " << j << ": got " << got[i * nr + j] << ", expected " << ref[i][j];
        return m.str();
      }
  if (got[nq * nr] != kSentinel) return "wrote past the end of the output";
  return {};
}

const std::vector<std::size_t> kWidths = {1,    7,       63, 64, 65, 128, 200, 256, 486, 512, 513, 768, 256 + 16 * 16,
                                          1024, 2048 + 5};
const std::vector<std::size_t> kRowCounts = {0, 1, 7, 8, 9, 33, 1000};
const std::vector<std::size_t> kQueryCounts = {1, 3, 8, 9, 17};

std::vector<const hm::Kernel*> runnable_kernels() {
  std::vector<const hm::Kernel*> ks;
  for (const hm::Kernel* k : hm::compiled()) {
    if (hm::supported(*k))
      ks.push_back(k);
    else
      WARN("Hamming kernel " << k->name << " is not supported by this CPU (" << hm::cpu_features() << "): not tested");
  }
  return ks;
}

// Checks distance, one_to_many and many_to_many of every runnable kernel for strings of `bits` bits.
void check_width(std::size_t bits, const std::vector<std::size_t>& row_counts,
                 const std::vector<std::size_t>& query_counts, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const std::size_t words = vpr::words_for(bits);
  const std::size_t max_n = *std::max_element(row_counts.begin(), row_counts.end());
  const std::size_t max_q = *std::max_element(query_counts.begin(), query_counts.end());
  const std::vector<Words> rows = make_strings(bits, max_n, rng);
  std::vector<Words> queries = make_strings(bits, max_q, rng);
  if (max_n > 2 && max_q > 1) queries[1] = rows[2];  // a distance of 0
  std::vector<std::vector<std::uint32_t>> ref(max_q, std::vector<std::uint32_t>(max_n));
  for (std::size_t i = 0; i < max_q; ++i)
    for (std::size_t j = 0; j < max_n; ++j) ref[i][j] = hm::naive_distance(queries[i].data(), rows[j].data(), words);

  const std::vector<const hm::Kernel*> kernels = runnable_kernels();
  std::size_t config = 0;
  for (std::size_t n : row_counts) {
    for (std::size_t nq : query_counts) {
      ++config;
      // Vary the layouts: stride == words or larger, rows 64-byte aligned or offset by one word.
      const std::size_t r_stride = words + config % 3;
      const std::size_t q_stride = words + (config / 3) % 2;
      const std::size_t r_offset = config % 2;
      const std::size_t q_offset = (config / 2) % 2;
      const Layout r = lay_out(rows, n, r_stride, r_offset);
      const Layout q = lay_out(queries, nq, q_stride, q_offset);
      for (const hm::Kernel* k : kernels) {
        INFO("kernel " << k->name << ", bits " << bits << ", n " << n << ", nq " << nq << ", row stride " << r_stride
                       << ", query stride " << q_stride << ", offsets " << r_offset << "/" << q_offset);
        std::vector<std::uint32_t> out(nq * n + 1, kSentinel);
        k->many_to_many(q.data, nq, q_stride, r.data, n, r_stride, words, out.data());
        const std::string mismatch = compare(out, ref, nq, n);
        INFO("many_to_many: " << mismatch);
        CHECK(mismatch.empty());

        std::vector<std::uint32_t> one(n + 1, kSentinel);
        const std::size_t qi = nq - 1;
        k->one_to_many(q.data + qi * q_stride, r.data, n, r_stride, words, one.data());
        bool one_ok = one[n] == kSentinel;
        for (std::size_t j = 0; j < n; ++j) one_ok = one_ok && one[j] == ref[qi][j];
        CHECK(one_ok);

        bool dist_ok = true;
        for (std::size_t j = 0; j < n; ++j)
          dist_ok = dist_ok && k->distance(q.data + qi * q_stride, r.data + j * r_stride, words) == ref[qi][j];
        CHECK(dist_ok);
      }
    }
  }
}

constexpr std::uint32_t kNone = 0xFFFFFFFFU;

// The four outputs of Kernel::nearest.
struct Nearest {
  std::vector<std::uint32_t> q_best, q_arg, r_best, r_arg;
};

// Kernel::nearest by its definition, from d[i][j] = naive_distance(query i, row j), i < nq, j < nr: the
// unlimited mutual nearest neighbours, then, as the contract of `limit` says, "no neighbour" for every
// query or row whose nearest distance is above the limit.
Nearest naive_nearest(const std::vector<std::vector<std::uint32_t>>& d, std::size_t nq, std::size_t nr,
                      std::uint32_t limit = kNone) {
  Nearest n{std::vector<std::uint32_t>(nq, kNone), std::vector<std::uint32_t>(nq, kNone),
            std::vector<std::uint32_t>(nr, kNone), std::vector<std::uint32_t>(nr, kNone)};
  for (std::size_t i = 0; i < nq; ++i)
    for (std::size_t j = 0; j < nr; ++j) {
      const std::uint32_t x = d[i][j];
      if (x < n.q_best[i]) {
        n.q_best[i] = x;
        n.q_arg[i] = static_cast<std::uint32_t>(j);
      }
      if (x < n.r_best[j]) {
        n.r_best[j] = x;
        n.r_arg[j] = static_cast<std::uint32_t>(i);
      }
    }
  const auto cut = [limit](std::vector<std::uint32_t>& best, std::vector<std::uint32_t>& arg) {
    for (std::size_t x = 0; x < best.size(); ++x)
      if (best[x] > limit) best[x] = arg[x] = kNone;
  };
  cut(n.q_best, n.q_arg);
  cut(n.r_best, n.r_arg);
  return n;
}

std::vector<std::vector<std::uint32_t>> naive_distances(const std::vector<Words>& queries,
                                                        const std::vector<Words>& rows) {
  std::vector<std::vector<std::uint32_t>> d(queries.size(), std::vector<std::uint32_t>(rows.size()));
  for (std::size_t i = 0; i < queries.size(); ++i)
    for (std::size_t j = 0; j < rows.size(); ++j)
      d[i][j] = hm::naive_distance(queries[i].data(), rows[j].data(), queries[i].size());
  return d;
}

// Runs k.nearest and compares its outputs with `want`; returns a description of the first difference,
// if any (including a write past the nq or nr entries of an output).
std::string check_nearest(const hm::Kernel& k, const Layout& q, std::size_t nq, std::size_t q_stride, const Layout& r,
                          std::size_t nr, std::size_t r_stride, std::size_t words, const Nearest& want,
                          std::uint32_t limit = kNone) {
  Nearest got{std::vector<std::uint32_t>(nq + 1, kSentinel), std::vector<std::uint32_t>(nq + 1, kSentinel),
              std::vector<std::uint32_t>(nr + 1, kSentinel), std::vector<std::uint32_t>(nr + 1, kSentinel)};
  k.nearest(q.data, nq, q_stride, r.data, nr, r_stride, words, got.q_best.data(), got.q_arg.data(), got.r_best.data(),
            got.r_arg.data(), limit);
  const auto diff = [](const char* what, std::vector<std::uint32_t>& g,
                       const std::vector<std::uint32_t>& w) -> std::string {
    if (g.back() != kSentinel) return std::string(what) + ": wrote past the end";
    g.pop_back();
    for (std::size_t x = 0; x < w.size(); ++x)
      if (g[x] != w[x]) {
        std::ostringstream m;
        m << what << "[" << x << "]: got " << g[x] << ", expected " << w[x];
        return m.str();
      }
    return {};
  };
  for (std::string m : {diff("q_best", got.q_best, want.q_best), diff("q_arg", got.q_arg, want.q_arg),
                        diff("r_best", got.r_best, want.r_best), diff("r_arg", got.r_arg, want.r_arg)})
    if (!m.empty()) return m;
  return {};
}

// `count` strings of `words` words drawn from `pool` distinct low-entropy strings (3 random bits per
// word): distances take few values and every minimum is shared by many rows or queries. With
// `nonzero`, bit 0 is set in every string (so that an all-zero row, such as padding, is nearer to an
// all-zero query than every real row).
std::vector<Words> make_tied_strings(std::size_t words, std::size_t count, std::size_t pool, bool nonzero,
                                     std::mt19937_64& rng) {
  std::vector<Words> distinct(pool, Words(words, 0));
  for (Words& s : distinct) {
    for (std::uint64_t& w : s) w = (rng() & 0x7) << (rng() % 61);
    if (nonzero) s[0] |= 1;
  }
  std::vector<Words> s(count);
  for (Words& x : s) x = distinct[rng() % pool];
  return s;
}

// The limits the nearest tests try for strings of `words` words: none, 0, small, a typical match
// threshold (bits / 10), both sides of the limits where the AVX-512 kernel lengthens the prefix it
// prunes on (2 words up to 35, 3 up to 53, 4 up to 72), large ones and the largest distance.
std::vector<std::uint32_t> test_limits(std::size_t words) {
  const auto bits = static_cast<std::uint32_t>(64 * words);
  std::vector<std::uint32_t> l = {kNone, 0, 3, bits / 10, 35, 36, 53, 54, 72, 73, bits / 2, bits - 1, bits};
  std::sort(l.begin(), l.end());
  l.erase(std::unique(l.begin(), l.end()), l.end());
  return l;
}

// Kernel::nearest of every runnable kernel against naive_nearest for the first nq queries x the first
// nr rows, for every nq in q_sizes, nr in r_sizes and limit in `limits`, with strides of words or more.
void check_nearest_sizes(const std::vector<Words>& queries, const std::vector<Words>& rows,
                         const std::vector<std::size_t>& q_sizes, const std::vector<std::size_t>& r_sizes,
                         const std::vector<std::uint32_t>& limits = {kNone}) {
  const std::size_t words = rows[0].size();
  const std::vector<std::vector<std::uint32_t>> d = naive_distances(queries, rows);
  const std::vector<const hm::Kernel*> kernels = runnable_kernels();
  std::size_t config = 0;
  for (std::size_t nq : q_sizes)
    for (std::size_t nr : r_sizes) {
      ++config;
      const std::size_t r_stride = words + config % 3;
      const std::size_t q_stride = words + (config / 3) % 2;
      const Layout r = lay_out(rows, nr, r_stride, config % 2);
      const Layout q = lay_out(queries, nq, q_stride, (config / 2) % 2);
      for (const std::uint32_t limit : limits) {
        const Nearest want = naive_nearest(d, nq, nr, limit);
        for (const hm::Kernel* k : kernels) {
          INFO("kernel " << k->name << ", words " << words << ", nq " << nq << ", nr " << nr << ", limit " << limit
                         << ", query stride " << q_stride << ", row stride " << r_stride);
          const std::string mismatch = check_nearest(*k, q, nq, q_stride, r, nr, r_stride, words, want, limit);
          INFO(mismatch);
          CHECK(mismatch.empty());
        }
      }
    }
}

// Flips `count` distinct bits of s among words [w0, w1) (all of them if count is larger).
void flip_bits(Words& s, std::size_t w0, std::size_t w1, std::size_t count, std::mt19937_64& rng) {
  std::vector<std::size_t> bits;
  for (std::size_t b = 64 * w0; b < 64 * w1; ++b) bits.push_back(b);
  std::shuffle(bits.begin(), bits.end(), rng);
  for (std::size_t x = 0; x < std::min(count, bits.size()); ++x) s[bits[x] / 64] ^= std::uint64_t{1} << (bits[x] % 64);
}

// Queries near rows for a given limit, built to expose a wrong skip of a kernel that prunes on a
// prefix of the words: per query, by i % 8, a random string or a copy of a random row with (bit counts
// capped at the bits available, "the prefix" = the first p words, p = 1 + (i / 8) % words, so that
// every prefix length a kernel may choose is hit)
//   1: `limit` bits flipped, all in the prefix (prefix distance = distance = limit: a tie at exactly
//      the limit, which must not be skipped);
//   2: limit + 1 bits flipped in the prefix (just above the limit everywhere);
//   3: `limit` bits flipped after the prefix (prefix distance 0);
//   4: the prefix kept, the rest random (close prefix, far string);
//   5: the prefix random, the rest kept (far prefix, close rest);
//   6: limit / 2 bits flipped anywhere, the row also copied to a later row (a tie between rows);
//   7: one bit flipped in the last word, and the query itself copied to the next query (a tie between
//      queries).
// Rows and queries are otherwise random, so that most tiles have one near row among 15 far ones.
void make_near_pairs(std::size_t words, std::size_t nq, std::size_t nr, std::uint32_t limit, std::mt19937_64& rng,
                     std::vector<Words>& queries, std::vector<Words>& rows) {
  rows.assign(nr, Words(words));
  for (Words& r : rows)
    for (std::uint64_t& w : r) w = rng();
  queries.assign(nq, Words(words));
  for (Words& q : queries)
    for (std::uint64_t& w : q) w = rng();
  const std::size_t near = std::min<std::size_t>(limit, 64 * words);
  for (std::size_t i = 0; i < nq; ++i) {
    const std::size_t kind = i % 8;
    if (kind == 0) continue;  // random, or the copy made by kind 7
    const std::size_t prefix = 1 + (i / 8) % words;
    const auto p = static_cast<std::ptrdiff_t>(prefix);
    Words& q = queries[i];
    const Words random = q;
    const std::size_t j = rng() % nr;
    q = rows[j];
    switch (kind) {
      case 1:
        flip_bits(q, 0, prefix, near, rng);
        break;
      case 2:
        flip_bits(q, 0, prefix, near + 1, rng);
        break;
      case 3:
        flip_bits(q, words > prefix ? prefix : 0, words, near, rng);
        break;
      case 4:
        std::copy(random.begin() + p, random.end(), q.begin() + p);
        break;
      case 5:
        std::copy(random.begin(), random.begin() + p, q.begin());
        break;
      case 6:
        flip_bits(q, 0, words, near / 2, rng);
        if (j + 1 < nr) rows[j + 1 + rng() % (nr - j - 1)] = rows[j];
        break;
      default:  // 7
        flip_bits(q, words - 1, words, 1, rng);
        if (i + 1 < nq) queries[i + 1] = q;
        break;
    }
  }
}

}  // namespace

TEST_CASE("hamming: naive_distance counts differing bits", "[hamming]") {
  const std::uint64_t zero[3] = {0, 0, 0};
  const std::uint64_t ones[3] = {~std::uint64_t{0}, ~std::uint64_t{0}, 0x7};
  const std::uint64_t some[3] = {0x8000000000000001ULL, 0x10, 0x4};
  CHECK(hm::naive_distance(zero, zero, 3) == 0);
  CHECK(hm::naive_distance(zero, ones, 3) == 131);
  CHECK(hm::naive_distance(ones, zero, 3) == 131);
  CHECK(hm::naive_distance(zero, some, 3) == 4);
  CHECK(hm::naive_distance(ones, some, 3) == 127);
  CHECK(hm::naive_distance(zero, ones, 0) == 0);
  CHECK(hm::naive_distance(zero, ones, 1) == 64);
}

TEST_CASE("hamming: every supported kernel matches the reference at every width", "[hamming]") {
  std::uint64_t seed = 1;
  for (std::size_t bits : kWidths) {
    SECTION("width " + std::to_string(bits)) { check_width(bits, kRowCounts, kQueryCounts, seed); }
    ++seed;
  }
}

TEST_CASE("hamming: kernels handle more queries than one block and long strings", "[hamming]") {
  // 8192 and 4160 bits: 128 and 65 words, heap scratch buffers and several query blocks per call.
  check_width(8192, {0, 1, 15, 16, 17, 37}, {40}, 99);
  check_width(4096 + 64, {5, 33}, {3, 70}, 98);
}

TEST_CASE("hamming: kernels give the extreme distances", "[hamming]") {
  for (std::size_t bits : kWidths) {
    const std::size_t words = vpr::words_for(bits);
    Words zero(words, 0);
    Words ones(words, ~std::uint64_t{0});
    ones[words - 1] &= last_word_mask(bits);
    std::vector<Words> rows;
    for (std::size_t i = 0; i < 19; ++i) rows.push_back(i % 2 == 0 ? ones : zero);
    const Layout r = lay_out(rows, rows.size(), words, 1);
    for (const hm::Kernel* k : runnable_kernels()) {
      INFO("kernel " << k->name << ", bits " << bits);
      CHECK(k->distance(zero.data(), ones.data(), words) == bits);
      CHECK(k->distance(ones.data(), ones.data(), words) == 0);
      std::vector<std::uint32_t> out(2 * rows.size());
      const std::vector<Words> qs = {zero, ones};
      const Layout q = lay_out(qs, 2, words, 0);
      k->many_to_many(q.data, 2, words, r.data, rows.size(), words, words, out.data());
      bool ok = true;
      for (std::size_t j = 0; j < rows.size(); ++j) {
        ok = ok && out[j] == (j % 2 == 0 ? bits : 0);
        ok = ok && out[rows.size() + j] == (j % 2 == 0 ? 0 : bits);
      }
      CHECK(ok);
    }
  }
}

#if defined(__linux__)
TEST_CASE("hamming: kernels never read past the last row", "[hamming]") {
  // The rows end exactly at a page that is not readable: a kernel that loads whole vectors past the
  // end of the data (instead of masked or narrower loads) crashes here.
  const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
  void* mem = mmap(nullptr, 2 * page, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  REQUIRE(mem != MAP_FAILED);
  REQUIRE(mprotect(static_cast<char*>(mem) + page, page, PROT_NONE) == 0);
  auto* end = reinterpret_cast<std::uint64_t*>(static_cast<char*>(mem) + page);
  std::mt19937_64 rng(7);
  for (std::size_t bits : {64UL, 128UL, 200UL, 256UL, 486UL, 512UL, 513UL, 768UL, 2053UL}) {
    const std::size_t words = vpr::words_for(bits);
    for (std::size_t n : {1UL, 3UL, 9UL, 17UL}) {
      if (n * words > page / 8) continue;
      const std::vector<Words> rows = make_strings(bits, n, rng);
      const std::vector<Words> qs = make_strings(bits, 3, rng);
      std::uint64_t* data = end - n * words;
      for (std::size_t j = 0; j < n; ++j) std::copy(rows[j].begin(), rows[j].end(), data + j * words);
      for (const hm::Kernel* k : runnable_kernels()) {
        INFO("kernel " << k->name << ", bits " << bits << ", n " << n);
        std::vector<std::uint32_t> out(3 * n);
        std::vector<std::uint32_t> one(n);
        const Layout q = lay_out(qs, 3, words, 1);
        k->many_to_many(q.data, 3, words, data, n, words, words, out.data());
        k->one_to_many(q.data + 2 * words, data, n, words, words, one.data());
        bool ok = true;
        for (std::size_t i = 0; i < 3; ++i)
          for (std::size_t j = 0; j < n; ++j)
            ok = ok && out[i * n + j] == hm::naive_distance(qs[i].data(), rows[j].data(), words);
        for (std::size_t j = 0; j < n; ++j)
          ok = ok && one[j] == hm::naive_distance(qs[2].data(), rows[j].data(), words);
        const std::uint64_t* last = data + (n - 1) * words;
        ok = ok && k->distance(last, last, words) == 0;
        CHECK(ok);
      }
    }
  }
  munmap(mem, 2 * page);
}
#endif

TEST_CASE("hamming: nearest matches the naive double loop", "[hamming]") {
  const std::vector<std::size_t> sizes = {0, 1, 15, 16, 17, 31, 33, 1000};
  std::uint64_t seed = 200;
  for (std::size_t words : {1UL, 2UL, 3UL, 4UL, 5UL, 6UL, 7UL, 8UL, 9UL, 12UL, 16UL, 17UL, 33UL}) {
    SECTION("words " + std::to_string(words) + ", random") {
      std::mt19937_64 rng(seed);
      const std::vector<Words> rows = make_strings(64 * words, 1000, rng);
      std::vector<Words> queries = make_strings(64 * words, 1000, rng);
      queries[1] = rows[999];  // distance 0 only at the last row (unless a random string repeats)
      queries[2] = rows[16];
      check_nearest_sizes(queries, rows, sizes, sizes);
    }
    SECTION("words " + std::to_string(words) + ", many ties") {
      std::mt19937_64 rng(seed + 1);
      const std::vector<Words> rows = make_tied_strings(words, 1000, 3, true, rng);
      std::vector<Words> queries = make_tied_strings(words, 1000, 3, false, rng);
      for (std::size_t i = 0; i < queries.size(); i += 7) queries[i] = rows[(i * 13) % rows.size()];
      for (std::size_t i = 3; i < queries.size(); i += 10) queries[i] = Words(words, 0);
      check_nearest_sizes(queries, rows, sizes, sizes);
    }
    seed += 2;
  }
}

TEST_CASE("hamming: nearest with a limit matches the naive double loop", "[hamming]") {
  // The grid of the test above (fewer sizes) at every limit of test_limits.
  const std::vector<std::size_t> sizes = {0, 1, 16, 17, 33, 300};
  std::uint64_t seed = 300;
  for (std::size_t words : {1UL, 2UL, 3UL, 4UL, 5UL, 6UL, 7UL, 8UL, 9UL, 12UL, 16UL, 17UL, 33UL}) {
    SECTION("words " + std::to_string(words) + ", random") {
      std::mt19937_64 rng(seed);
      const std::vector<Words> rows = make_strings(64 * words, 300, rng);
      std::vector<Words> queries = make_strings(64 * words, 300, rng);
      queries[1] = rows[299];
      queries[2] = rows[16];
      check_nearest_sizes(queries, rows, sizes, sizes, test_limits(words));
    }
    SECTION("words " + std::to_string(words) + ", many ties") {
      std::mt19937_64 rng(seed + 1);
      const std::vector<Words> rows = make_tied_strings(words, 300, 3, true, rng);
      std::vector<Words> queries = make_tied_strings(words, 300, 3, false, rng);
      for (std::size_t i = 0; i < queries.size(); i += 7) queries[i] = rows[(i * 13) % rows.size()];
      for (std::size_t i = 3; i < queries.size(); i += 10) queries[i] = Words(words, 0);
      check_nearest_sizes(queries, rows, sizes, sizes, test_limits(words));
    }
    seed += 2;
  }
}

TEST_CASE("hamming: nearest with a limit on near pairs (close prefixes, far prefixes, ties at the limit)",
          "[hamming]") {
  // Per limit, data planted around that limit (make_near_pairs), with the limit itself and its
  // neighbours: more queries than one AVX-512 query block and more rows than one super-tile for the
  // wider strings.
  std::uint64_t seed = 400;
  for (std::size_t words : {1UL, 2UL, 3UL, 4UL, 5UL, 6UL, 8UL, 9UL, 16UL, 33UL}) {
    for (const std::uint32_t planted : test_limits(words)) {
      if (planted == kNone) continue;
      SECTION("words " + std::to_string(words) + ", planted at " + std::to_string(planted)) {
        std::mt19937_64 rng(seed);
        std::vector<Words> queries, rows;
        const std::size_t nq = words >= 8 ? 600 : 200;
        make_near_pairs(words, nq, 333, planted, rng, queries, rows);
        std::vector<std::uint32_t> limits = {planted, kNone};
        if (planted > 0) limits.push_back(planted - 1);
        limits.push_back(planted + 1);
        check_nearest_sizes(queries, rows, {nq, 17}, {333, 16, 1}, limits);
      }
      ++seed;
    }
  }
}

TEST_CASE("hamming: nearest past 16-bit indices and distances", "[hamming]") {
  // The AVX-512 kernel packs a distance and an index into 16 bits each and falls back to blocks of
  // many_to_many beyond that: both sides of each limit, with the winner at an index >= 65536.
  struct Case {
    std::size_t words, nq, nr;
  };
  for (const Case c : {Case{1, 3, 65536}, Case{1, 3, 70000}, Case{1, 65536, 2}, Case{1, 70000, 3}, Case{1023, 4, 19},
                       Case{1024, 4, 19}}) {
    INFO("words " << c.words << ", nq " << c.nq << ", nr " << c.nr);
    std::mt19937_64 rng(c.words + c.nq + c.nr);
    std::vector<Words> rows = make_strings(64 * c.words, c.nr, rng);
    std::vector<Words> queries = make_strings(64 * c.words, c.nq, rng);
    rows[c.nr - 1] = queries[1];
    queries[c.nq - 1] = rows[1];
    check_nearest_sizes(queries, rows, {c.nq}, {c.nr}, {kNone, 0, static_cast<std::uint32_t>(6 * c.words)});
  }
  for (std::size_t words : {1023UL, 1024UL}) {
    // Every distance is the largest possible, 64 * words.
    INFO("words " << words << ", all distances maximal");
    const std::vector<Words> rows(17, Words(words, ~std::uint64_t{0}));
    const std::vector<Words> queries(3, Words(words, 0));
    const auto bits = static_cast<std::uint32_t>(64 * words);
    check_nearest_sizes(queries, rows, {3}, {17}, {kNone, bits, bits - 1, 0xFFFFU, 0x10000U});
  }
}

TEST_CASE("hamming: the kernel list and lookup by name", "[hamming]") {
  const auto kernels = hm::compiled();
  REQUIRE(!kernels.empty());
  CHECK(std::string(kernels[0]->name) == "generic");
  std::set<std::string> names;
  for (const hm::Kernel* k : kernels) {
    REQUIRE(k != nullptr);
    REQUIRE(k->name != nullptr);
    CHECK(k->distance != nullptr);
    CHECK(k->one_to_many != nullptr);
    CHECK(k->many_to_many != nullptr);
    CHECK(k->nearest != nullptr);
    names.insert(k->name);
    CHECK(&hm::by_name(k->name) == k);
  }
  CHECK(names.size() == kernels.size());
  CHECK(hm::supported(hm::by_name("generic")));
#if VPR_HAMMING_X86
  CHECK(names == std::set<std::string>{"generic", "popcnt", "avx2", "avx512-vpopcntdq"});
#endif
  CHECK_THROWS_AS(hm::by_name("nope"), vpr::UsageError);
  CHECK_THROWS_AS(hm::by_name(""), vpr::UsageError);
  CHECK_THROWS_AS(hm::by_name("AVX2"), vpr::UsageError);
  CHECK_THROWS_WITH(hm::by_name("sse9"), Catch::Contains("sse9") && Catch::Contains("generic"));
}

TEST_CASE("hamming: best() is the highest supported kernel", "[hamming]") {
  const hm::Kernel& b = hm::best();
  CHECK(hm::supported(b));
  bool after = false;
  for (const hm::Kernel* k : hm::compiled()) {
    if (after) CHECK_FALSE(hm::supported(*k));
    if (k == &b) after = true;
  }
  CHECK(after);
  CHECK(hm::supported(hm::active()));
}

TEST_CASE("hamming: cpu_features names known features consistent with supported()", "[hamming]") {
  const std::string f = hm::cpu_features();
  std::istringstream in(f);
  std::set<std::string> features;
  for (std::string word; in >> word;) features.insert(word);
  for (const std::string& word : features) {
    INFO(word);
    CHECK(std::set<std::string>{"popcnt", "avx2", "avx512f", "avx512bw", "avx512vpopcntdq"}.count(word) == 1);
  }
#if VPR_HAMMING_X86
  CHECK(hm::supported(hm::by_name("popcnt")) == (features.count("popcnt") == 1));
  CHECK(hm::supported(hm::by_name("avx2")) == (features.count("avx2") == 1 && features.count("popcnt") == 1));
  CHECK(hm::supported(hm::by_name("avx512-vpopcntdq")) ==
        (features.count("avx512f") == 1 && features.count("avx512vpopcntdq") == 1 && features.count("popcnt") == 1));
#endif
}

TEST_CASE("hamming: select() switches the active kernel and rejects bad names", "[hamming]") {
  const hm::Kernel& before = hm::active();
  for (const hm::Kernel* k : hm::compiled()) {
    if (hm::supported(*k)) {
      hm::select(k->name);
      CHECK(&hm::active() == k);
      const std::uint64_t a[2] = {0xFF, 1};
      const std::uint64_t b[2] = {0x0F, 0};
      CHECK(hm::distance(a, b, 2) == 5);
    } else {
      CHECK_THROWS_AS(hm::select(k->name), vpr::UsageError);
    }
  }
  CHECK_THROWS_AS(hm::select("nope"), vpr::UsageError);
  hm::select(before.name);
  CHECK(&hm::active() == &before);
}

TEST_CASE("hamming: VPR_HAMMING_KERNEL values", "[hamming]") {
  namespace d = vpr::hamming::detail;
  CHECK(&d::kernel_from_env_value(nullptr) == &hm::best());
  CHECK(&d::kernel_from_env_value("") == &hm::best());
  CHECK(&d::kernel_from_env_value("generic") == &hm::by_name("generic"));
  for (const hm::Kernel* k : hm::compiled()) {
    if (hm::supported(*k))
      CHECK(&d::kernel_from_env_value(k->name) == k);
    else
      CHECK_THROWS_WITH(d::kernel_from_env_value(k->name), Catch::Contains("VPR_HAMMING_KERNEL"));
  }
  CHECK_THROWS_AS(d::kernel_from_env_value("fastest"), vpr::UsageError);
  CHECK_THROWS_WITH(d::kernel_from_env_value("fastest"),
                    Catch::Contains("VPR_HAMMING_KERNEL") && Catch::Contains("fastest") && Catch::Contains("generic"));
  CHECK_THROWS_AS(d::kernel_from_env_value(" popcnt"), vpr::UsageError);
}

TEST_CASE("hamming::distance uses the active kernel", "[hamming]") {
  std::mt19937_64 rng(3);
  const std::vector<Words> s = make_strings(486, 20, rng);
  for (std::size_t i = 0; i + 1 < s.size(); ++i)
    CHECK(hm::distance(s[i].data(), s[i + 1].data(), s[i].size()) ==
          hm::naive_distance(s[i].data(), s[i + 1].data(), s[i].size()));
}

TEST_CASE("hamming: active() and the kernels can be used from several threads at once", "[hamming]") {
  std::mt19937_64 rng(11);
  const std::size_t bits = 256;
  const std::size_t words = vpr::words_for(bits);
  const std::vector<Words> rows = make_strings(bits, 100, rng);
  const std::vector<Words> qs = make_strings(bits, 5, rng);
  const Layout r = lay_out(rows, rows.size(), words, 0);
  const Layout q = lay_out(qs, qs.size(), words, 0);
  std::vector<std::uint32_t> ref(qs.size() * rows.size());
  for (std::size_t i = 0; i < qs.size(); ++i)
    for (std::size_t j = 0; j < rows.size(); ++j)
      ref[i * rows.size() + j] = hm::naive_distance(qs[i].data(), rows[j].data(), words);

  std::atomic<int> wrong{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      std::vector<std::uint32_t> out(ref.size());
      for (int it = 0; it < 200; ++it) {
        const hm::Kernel& k = hm::active();
        k.many_to_many(q.data, qs.size(), words, r.data, rows.size(), words, words, out.data());
        if (out != ref) ++wrong;
        if (hm::distance(q.data, r.data, words) != ref[0]) ++wrong;
      }
    });
  for (std::thread& t : threads) t.join();
  CHECK(wrong.load() == 0);
}

// Descriptor matching of verify.hpp: mutual nearest neighbours through the Hamming kernels.
#include <algorithm>
#include <limits>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/metric.hpp>
#include <vpr/verify/verify.hpp>

namespace vpr::verify {

namespace {

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

}  // namespace

Matcher::Matcher(const Header& layout, bool with_cues)
    : layout_(layout),
      metric_(layout),
      with_cues_(with_cues),
      distance_bits_(with_cues ? layout.augmented_bits() : layout.base_bits) {
  if (!with_cues && layout.base_bits == 0)
    throw FormatError("descriptor layout " + layout.layout_string() + " has no base bits");
}

BitMatrix Matcher::pack(const ImageRecord& record) const {
  if (with_cues_) return metric_.pack(record);
  // The base descriptor: the first base_bits bits of every stored string (append-mode cue copies
  // follow them, formats/cues.md), padding bits cleared.
  const std::size_t n = record.size();
  if (record.descriptors.rows() != n || record.descriptors.bits() < layout_.base_bits)
    throw FormatError("image '" + record.name + "': descriptors do not have the layout " + layout_.layout_string());
  BitMatrix rows(layout_.base_bits, n);
  const std::size_t words = rows.stride_words();
  const std::uint32_t tail = layout_.base_bits % 64;
  for (std::size_t r = 0; r < n; ++r) {
    std::uint64_t* out = rows.row(r);
    std::copy_n(record.descriptors.row(r), words, out);
    if (tail != 0) out[words - 1] &= (std::uint64_t{1} << tail) - 1;
  }
  return rows;
}

std::vector<Match> Matcher::match(const BitMatrix& query, const BitMatrix& reference, const MatchOptions& options,
                                  Scratch& s) const {
  const std::size_t nq = query.rows(), nr = reference.rows();
  std::vector<Match> out;
  if (nq == 0 || nr == 0) return out;
  s.q_best.resize(nq);
  s.q_arg.resize(nq);
  s.r_best.resize(nr);
  s.r_arg.resize(nr);
  const std::size_t qs = query.stride_words(), rs = reference.stride_words();
  const search::Metric& metric = metric_;
  const bool plain = !with_cues_ || metric.plain();
  const bool ratio = options.ratio > 0;
  if (plain && !ratio) {
    // Within the threshold the kernel's limited search gives the exact mutual neighbours (hamming.hpp).
    metric.kernel().nearest(query.data(), nq, qs, reference.data(), nr, rs, qs, s.q_best.data(), s.q_arg.data(),
                            s.r_best.data(), s.r_arg.data(), options.threshold);
  } else {
    // The whole distance matrix: the ratio test needs each query's second nearest distance too.
    s.dist.resize(nq * nr);
    if (plain)
      metric.kernel().many_to_many(query.data(), nq, qs, reference.data(), nr, rs, qs, s.dist.data());
    else
      metric.many_to_many(query.data(), nq, qs, reference.data(), nr, rs, s.dist.data(), s.tmp);
    std::fill(s.r_best.begin(), s.r_best.end(), kNone);
    std::fill(s.r_arg.begin(), s.r_arg.end(), kNone);
    s.tmp.resize(nq);  // the second nearest distance of each query
    for (std::size_t i = 0; i < nq; ++i) {
      const std::uint32_t* d = s.dist.data() + i * nr;
      std::uint32_t best = kNone, second = kNone, arg = kNone;
      for (std::size_t j = 0; j < nr; ++j) {
        if (d[j] < best) {
          second = best;
          best = d[j];
          arg = static_cast<std::uint32_t>(j);
        } else if (d[j] < second) {
          second = d[j];
        }
        if (d[j] < s.r_best[j]) {
          s.r_best[j] = d[j];
          s.r_arg[j] = static_cast<std::uint32_t>(i);
        }
      }
      s.q_best[i] = best;
      s.q_arg[i] = arg;
      s.tmp[i] = second;
    }
  }
  for (std::size_t i = 0; i < nq; ++i) {
    const std::uint32_t d = s.q_best[i];
    if (d > options.threshold || s.q_arg[i] == kNone || s.r_arg[s.q_arg[i]] != i) continue;
    // Lowe's test: the nearest clearly nearer than the second (no second neighbour: kept).
    if (ratio && s.tmp[i] != kNone && !(static_cast<double>(d) < options.ratio * static_cast<double>(s.tmp[i])))
      continue;
    out.push_back({static_cast<std::uint32_t>(i), s.q_arg[i], d});
  }
  return out;
}

}  // namespace vpr::verify

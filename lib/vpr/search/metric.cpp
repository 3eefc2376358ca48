#include <vpr/search/metric.hpp>

#include <algorithm>

#include <vpr/core/error.hpp>

namespace vpr::search {

Metric::Metric(const Header& layout) : kernel_(&hamming::active()) {
  segments_.push_back({0, words_for(layout.descriptor_bits), layout.descriptor_bits, 1, 0});
  std::size_t word = segments_.front().words;
  for (const CueLayout& cue : layout.cues) {
    if (cue.mode != "weighted" || cue.weight == 0) continue;  // weight 0 ignores the cue (the paper's lambda = 0)
    segments_.push_back({word, words_for(cue.bits), cue.bits, cue.weight, cue.offset});
    word += segments_.back().words;
  }
  row_words_ = word;
  max_distance_ = layout.augmented_bits();
}

void Metric::many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
                          std::size_t nr, std::size_t r_stride, std::uint32_t* out,
                          std::vector<std::uint32_t>& scratch) const {
  const Segment& first = segments_.front();
  kernel_->many_to_many(queries, nq, q_stride, rows, nr, r_stride, first.words, out);
  if (plain()) return;
  scratch.resize(nq * nr);
  for (std::size_t k = 1; k < segments_.size(); ++k) {
    const Segment& s = segments_[k];
    kernel_->many_to_many(queries + s.word, nq, q_stride, rows + s.word, nr, r_stride, s.words, scratch.data());
    for (std::size_t i = 0; i < nq * nr; ++i) out[i] += s.weight * scratch[i];
  }
}

void Metric::append(const ImageRecord& record, BitMatrix& rows) const {
  const std::size_t n = record.size();
  if (record.descriptors.rows() != n || words_for(record.descriptors.bits()) != descriptor_words())
    throw FormatError("image '" + record.name + "': descriptors do not have the layout of the index");
  const std::size_t base = rows.rows();
  rows.resize(base + n);
  const std::size_t dw = descriptor_words();
  for (std::size_t r = 0; r < n; ++r) std::copy_n(record.descriptors.row(r), dw, rows.row(base + r));
  for (std::size_t k = 1; k < segments_.size(); ++k) {
    const Segment& s = segments_[k];
    if (record.cue_bits.rows() != n)
      throw FormatError("image '" + record.name + "': cue bits missing for a weighted cue");
    for (std::size_t r = 0; r < n; ++r) {
      std::uint64_t* out = rows.row(base + r) + s.word;
      for (std::uint32_t b = 0; b < s.bits; ++b)
        if (record.cue_bits.get(r, s.source + b)) out[b / 64] |= std::uint64_t{1} << (b % 64);
    }
  }
}

BitMatrix Metric::pack(const ImageRecord& record) const {
  BitMatrix rows(row_words_ * 64);
  rows.reserve(record.size());
  append(record, rows);
  return rows;
}

}  // namespace vpr::search

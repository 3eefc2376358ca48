// The distance a search method computes between two augmented descriptors of one layout
// (formats/cues.md): the Hamming distance of the stored descriptor strings (which already hold the
// append-mode cue copies) plus, for every weighted-mode cue, weight x the Hamming distance of its cue
// string. No cue string is ever replicated.
//
// Search methods store descriptors as packed rows of row_words() 64-bit words: segment 0 is the
// descriptor string, then one word-aligned segment per weighted cue with non-zero weight, its bits
// starting at bit 0 of the segment. Every segment is therefore a plain packed string, and a segment's
// distance over many rows is one kernel call with the row stride.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <vpr/core/bits.hpp>
#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/hamming.hpp>

namespace vpr::search {

struct Segment {
  std::size_t word = 0;      // first word of the segment in a row
  std::size_t words = 0;     // its length in words
  std::uint32_t bits = 0;    // its length in bits
  std::uint32_t weight = 1;  // multiplier of its Hamming distance
  std::uint32_t source = 0;  // segment 0: descriptor; else the weighted cue's offset in the cue bits
};

class Metric {
 public:
  explicit Metric(const Header& layout);

  const std::vector<Segment>& segments() const { return segments_; }
  std::size_t row_words() const { return row_words_; }
  std::size_t descriptor_words() const { return segments_.front().words; }
  // True when the distance is the plain Hamming distance of the rows (no weighted cue).
  bool plain() const { return segments_.size() == 1; }
  // Largest possible distance: the layout's augmented length.
  std::uint64_t max_distance() const { return max_distance_; }

  // Distance between two packed rows.
  std::uint32_t distance(const std::uint64_t* a, const std::uint64_t* b) const {
    if (plain()) return kernel_->distance(a, b, row_words_);
    std::uint32_t d = 0;
    for (const Segment& s : segments_) d += s.weight * kernel_->distance(a + s.word, b + s.word, s.words);
    return d;
  }
  // Distance matrix out[i * nr + j] between nq rows (stride q_stride words) and nr rows (stride
  // r_stride), one kernel call per segment.
  void many_to_many(const std::uint64_t* queries, std::size_t nq, std::size_t q_stride, const std::uint64_t* rows,
                    std::size_t nr, std::size_t r_stride, std::uint32_t* out,
                    std::vector<std::uint32_t>& scratch) const;

  // A record's descriptors (and weighted cue strings) as packed rows, row_words() words each.
  BitMatrix pack(const ImageRecord& record) const;
  // Appends the packed rows of `record` to `rows` (a matrix of row_words() * 64 bits).
  void append(const ImageRecord& record, BitMatrix& rows) const;

  const hamming::Kernel& kernel() const { return *kernel_; }

 private:
  std::vector<Segment> segments_;
  std::size_t row_words_ = 0;
  std::uint64_t max_distance_ = 0;
  const hamming::Kernel* kernel_;
};

}  // namespace vpr::search

// A reference vocabulary trainer for bench_bow, its quality yardstick: hierarchical
// k-means as Galvez-Lopez & Tardos (T-RO 2012) describe DBoW2's, written plainly
// from the paper and the k-means literature, not from DBoW2's code, and without any shortcut:
//   - every node with more than k descriptors is clustered: k-means++ seeding (Arthur & Vassilvitskii
//     2007: the first centre uniformly, each next one with probability proportional to the squared
//     distance to the nearest centre so far), then Lloyd iterations (nearest centre, ties to the lower
//     one; bitwise-majority centres, a tie giving a one) until no assignment changes;
//   - a node with at most k descriptors gets each descriptor as its own child, so every descriptor
//     reaches the deepest level its node allows (a single descriptor is a leaf);
//   - idf = ln(N / N_i) over the training images.
// Only plain (single-segment) layouts. The tree is written in ORB-SLAM's text format
// (formats/vocabulary.md sec. 3), so it is loaded through Vocabulary::read_text, as DBoW2's own
// vocabularies are.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vpr::bench {

struct ReferenceOptions {
  std::uint32_t k = 10, levels = 6;
  std::uint64_t seed = 0;
  std::uint32_t max_iterations = 1000;  // a safety bound only; convergence comes far earlier
};

// rows: n rows of row_words words (`bits` valid bits, whole bytes); offsets as Vocabulary::train.
// Returns the text-format vocabulary (tf-idf, L1 header) and the largest Lloyd iteration count seen.
std::string reference_vocabulary_text(const std::uint64_t* rows, std::size_t n, std::size_t row_words,
                                      std::uint32_t bits, const std::vector<std::uint64_t>& offsets,
                                      const ReferenceOptions& options, std::uint32_t* most_iterations = nullptr);

}  // namespace vpr::bench

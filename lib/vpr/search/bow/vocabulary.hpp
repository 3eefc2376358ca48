// The vocabulary tree of the bag of binary words (Galvez-Lopez & Tardos 2012, DBoW2):
// hierarchical k-means with k-means++ seeding and bitwise-majority centres, the greedy descent of a
// descriptor to its word, the weighting and scoring of bag-of-words vectors, and the two vocabulary
// file formats of formats/vocabulary.md (the fast binary one and ORB-SLAM's text format).
#pragma once

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include <vpr/core/bits.hpp>
#include <vpr/core/progress.hpp>
#include <vpr/search/metric.hpp>

namespace vpr::io {
class ByteSource;
}

namespace vpr::search {
class PayloadWriter;
class PayloadReader;
}  // namespace vpr::search

namespace vpr::search::bow {

// DBoW2's numbering (it is what ORB-SLAM's text header stores).
enum class Weighting : std::uint8_t { tfidf = 0, tf = 1, idf = 2, binary = 3 };
enum class Scoring : std::uint8_t { l1 = 0, l2 = 1, chi2 = 2, kl = 3, bhattacharyya = 4, dot = 5 };

std::string name(Weighting w);
std::string name(Scoring s);
Weighting parse_weighting(const std::string& text);  // UsageError for an unknown name
Scoring parse_scoring(const std::string& text);

// A bag-of-words vector: (word, weight) sorted by word, weights > 0.
using BowVector = std::vector<std::pair<std::uint32_t, double>>;

// Scales `v` to unit L1 norm (l1, chi2, kl, bhattacharyya), unit L2 norm (l2) or leaves it (dot).
void normalize(BowVector& v, Scoring s);
// The similarity of two normalised vectors (docs/vpr-query.md "Scores"; higher is better):
//   l1: 1 - ||v - w||_1 / 2      l2: 1 - ||v - w||_2 / sqrt(2)      chi2: 2 sum v_i w_i / (v_i + w_i)
//   kl: exp(-KL(v||w)), KL with w_i = DBL_EPSILON where w has no word i
//   bhattacharyya: sum sqrt(v_i w_i)    dot: sum v_i w_i
double score(Scoring s, const BowVector& v, const BowVector& w);
// ln(DBL_EPSILON): the KL divergence's stand-in for ln w_i of a word w lacks (as DBoW2).
double kl_log_epsilon();

struct TrainOptions {
  std::uint32_t k = 10;
  std::uint32_t levels = 6;
  Weighting weighting = Weighting::tfidf;
  Scoring scoring = Scoring::l1;
  std::uint64_t seed = 0;
  unsigned threads = 1;
  std::uint32_t max_iterations = 10;  // k-means iterations per node after the seeding
  // A node is clustered only if it holds at least min_split descriptors (0: k + 1); smaller nodes are
  // leaves (words), however shallow.
  std::uint32_t min_split = 0;
  ProgressFn progress;  // units: descriptors clustered, summed over the levels
};

class Vocabulary {
 public:
  static constexpr std::uint32_t kNone = 0xFFFFFFFFU;

  Vocabulary() = default;

  // Trains on n packed rows of `metric` (row_words() words each; image i's descriptors are rows
  // [offsets[i], offsets[i+1]), offsets[0] = 0, offsets.back() = n): hierarchical k-means, then idf = ln(N / N_i) with
  // N the images holding at least one descriptor and N_i those with a descriptor in word i. Deterministic for a seed,
  // any thread count. `layout` (Header::layout_string()) is recorded and checked by check_layout().
  static Vocabulary train(const Metric& metric, const std::string& layout, const std::uint64_t* rows, std::size_t n,
                          const std::vector<std::uint64_t>& offsets, const TrainOptions& options);

  std::uint32_t k() const { return k_; }
  std::uint32_t levels() const { return levels_; }
  // The number of descriptors it was trained on (formats/vocabulary.md sec. 2): the bow index's
  // min_train rule needs it; 0 when not recorded (ORB-SLAM's text format, binary files of 1.x).
  std::uint64_t trained_on() const { return trained_on_; }
  Weighting weighting() const { return weighting_; }
  Scoring scoring() const { return scoring_; }
  std::size_t row_words() const { return row_words_; }
  const std::string& layout() const { return layout_; }
  std::size_t nodes() const { return parent_.size(); }
  std::size_t words() const { return word_node_.size(); }
  std::uint32_t parent(std::uint32_t node) const { return parent_[node]; }
  std::uint32_t first_child(std::uint32_t node) const { return first_[node]; }
  std::uint32_t children(std::uint32_t node) const { return count_[node]; }
  std::uint32_t depth(std::uint32_t node) const { return depth_[node]; }
  double weight(std::uint32_t node) const { return weight_[node]; }
  const std::uint64_t* descriptor(std::uint32_t node) const { return desc_.data() + std::size_t{node} * row_words_; }
  std::uint32_t word_of_node(std::uint32_t node) const { return word_[node]; }  // kNone for inner nodes
  std::uint32_t node_of_word(std::uint32_t word) const { return word_node_[word]; }
  double word_weight(std::uint32_t word) const { return weight_[word_node_[word]]; }

  // The word of one row (greedy descent, ties to the first child); `at_level`, if given, receives
  // the node on its path at depth `level` (the leaf itself if the leaf is shallower).
  std::uint32_t word(const Metric& metric, const std::uint64_t* row, std::uint32_t level = 0,
                     std::uint32_t* at_level = nullptr) const;
  // The normalised vector of n rows (stride row_words()); `nodes`, if given, receives every row's
  // node at depth `level`.
  void transform(const Metric& metric, const std::uint64_t* rows, std::size_t n, Weighting weighting, Scoring scoring,
                 BowVector& out, std::vector<std::uint32_t>* words = nullptr, std::uint32_t level = 0,
                 std::vector<std::uint32_t>* nodes = nullptr) const;

  // Throws FormatError "<what>: ..." naming both layouts if rows of `layout` (its Metric `metric`)
  // cannot be transformed with this vocabulary.
  void check_layout(const Metric& metric, const std::string& layout, const std::string& what) const;

  // formats/vocabulary.md: the binary body (sec. 2, without the file's CRC) through a payload stream,
  // as index payloads embed it, and whole files.
  void write(PayloadWriter& out) const;
  static Vocabulary read(PayloadReader& in);
  void save(const std::string& path) const;
  // Loads a binary vocabulary or (detected by content) ORB-SLAM's text format; text imports take
  // `metric`/`layout` as theirs after checking the descriptor width against them.
  static Vocabulary load(const std::string& path, const Metric& metric, const std::string& layout);
  // ORB-SLAM's text format (formats/vocabulary.md sec. 3), streamed line by line (lines of at most
  // 1 MiB); messages name `in`.
  static Vocabulary read_text(io::ByteSource& in, const Metric& metric, const std::string& layout);
  void write_text(std::ostream& out, const Metric& metric) const;  // UsageError if the layout does not fit

  std::uint64_t memory_bytes() const;
  friend bool operator==(const Vocabulary&, const Vocabulary&) = default;
  // Equal but for the trained-on count, which ORB-SLAM's text format does not carry.
  bool same_tree(const Vocabulary& other) const;

 private:
  void finish();  // derives depth_, word_, word_node_ from the tree arrays
  std::uint32_t k_ = 10, levels_ = 6;
  Weighting weighting_ = Weighting::tfidf;
  Scoring scoring_ = Scoring::l1;
  std::size_t row_words_ = 0;
  std::uint64_t trained_on_ = 0;
  std::string layout_;
  std::vector<std::uint32_t> parent_;  // kNone for the root (node 0)
  std::vector<std::uint32_t> first_;   // first child (children are contiguous), 0 for a leaf
  std::vector<std::uint32_t> count_;   // number of children, 0 for a leaf
  std::vector<double> weight_;         // idf of a leaf (0 for inner nodes)
  std::vector<std::uint64_t> desc_;    // row_words_ words per node (the root's are 0)
  // derived
  std::vector<std::uint8_t> depth_;
  std::vector<std::uint32_t> word_;
  std::vector<std::uint32_t> word_node_;
};

}  // namespace vpr::search::bow

// HBST: the Hamming binary search tree of Schlegel & Grisetti (RA-L 2018) as that paper
// describes it; payload formats/index.md sec. 4.2.
//
// The tree splits a leaf holding at least `leaf` descriptors on the still-unused bit whose fraction
// of ones f is closest to 1/2, provided |0.5 - f| < delta (ties to the lowest bit); a leaf without
// such a bit stays a leaf until it receives new descriptors. Insertion routes each descriptor down its
// single path and appends it to the leaf; train() re-checks the touched leaves. Nothing is ever
// rebalanced. A query descriptor follows its single path and is compared with every descriptor of
// that leaf; it votes once for every database image with a descriptor within the threshold there.
//
// Storage: nodes in one vector (12 bytes each); every leaf keeps its entries contiguous in one vector
// of E = R + 1 words per entry: word 0 = image position | keypoint index << 32, then the R row words.
// That is byte for byte the payload's entry layout (u32 image, u32 keypoint, R words), so a leaf is
// saved and loaded with one call, and its rows are one strided block for the Hamming kernels.
//
// Training cost: the ones per bit are counted only when a touched leaf has reached `leaf` entries
// (8 table lookups per row word), not maintained on every insertion: at KITTI scale (bench_hbst)
// train() then costs ~0.05 ms per frame of 1000 descriptors, less than 256 counter updates per
// inserted descriptor would. A large leaf that stays unsplittable keeps its counts so that re-checking
// it after further insertions only counts the new entries.
#include <vpr/search/hbst/hbst.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <vpr/core/bits.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/search/payload.hpp>
#include <vpr/search/votes.hpp>

namespace vpr::search::hbst {

namespace {

constexpr std::uint32_t kLeafBit = std::numeric_limits<std::uint32_t>::max();
constexpr std::uint8_t kKindLeaf = 0;
constexpr std::uint8_t kKindSplit = 1;

struct Node {
  std::uint32_t bit = kLeafBit;     // split bit, or kLeafBit for a leaf
  std::uint32_t child[2] = {0, 0};  // split: the 0- and 1-subtrees (node indices); leaf: child[0] = leaf index
};

struct Leaf {
  std::vector<std::uint64_t> entries;  // n entries of E words (see the file comment)
  // A large leaf found unsplittable keeps its ones per bit over its first `counted` entries, so that
  // re-checking it after insertions counts only the new entries (entries are only ever appended).
  std::vector<std::uint32_t> ones;
  std::size_t counted = 0;
  std::uint32_t node = 0;     // its node
  bool unsplittable = false;  // checked, no bit qualified, nothing added since
  bool pending = false;       // in the list of leaves train() re-checks
};

// Leaves at least this large that stay unsplittable cache their bit counts (Leaf::ones).
constexpr std::size_t kCacheCountsFrom = 64;

inline bool bit_of(const std::uint64_t* row, std::uint32_t bit) { return ((row[bit >> 6] >> (bit & 63U)) & 1U) != 0; }

// Per-thread query scratch: vote counters and "last voter" stamps per image. Stamps come from a
// per-thread clock that only grows, so they never need resetting; counters are zeroed after each
// query for the images that were voted for.
struct Scratch {
  ImageVotes votes;
  std::vector<std::uint32_t> dist;
  std::vector<std::uint32_t> part;
};

class HbstIndex final : public Index {
 public:
  HbstIndex(const Header& layout, std::uint32_t leaf, double delta)
      : Index("hbst", layout),
        leaf_size_(leaf),
        delta_(delta),
        row_words_(metric().row_words()),
        entry_words_(row_words_ + 1) {
    reset();
  }

  nlohmann::json params() const override {
    return {{"delta", delta_}, {"leaf", static_cast<std::int64_t>(leaf_size_)}};
  }

  void train(const TrainContext&) override {  // splits on the calling thread: cheap per frame
    std::vector<std::uint32_t> work;
    work.swap(pending_);
    for (std::uint32_t l : work) leaves_[l].pending = false;
    std::vector<std::uint32_t> counts;
    std::vector<std::uint8_t> used;
    while (!work.empty()) {
      const std::uint32_t l = work.back();
      work.pop_back();
      if (size(leaves_[l]) < leaf_size_ || leaves_[l].unsplittable) continue;
      split(l, work, counts, used);
    }
  }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;
  std::uint64_t memory_bytes() const override;
  nlohmann::json stats() const override;
  void save_payload(PayloadWriter& out) const override;
  void load_payload(PayloadReader& in) override;

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override {
    const std::size_t n = rows.rows();
    std::vector<std::uint32_t> placed;  // leaf of every row appended so far, to undo a failed add
    placed.reserve(n);
    try {
      for (std::size_t r = 0; r < n; ++r) {
        const std::uint64_t* row = rows.row(r);
        const std::uint32_t l = route(row);
        Leaf& leaf = leaves_[l];
        const std::size_t at = leaf.entries.size();
        leaf.entries.resize(at + entry_words_);
        leaf.entries[at] = std::uint64_t{image} | (static_cast<std::uint64_t>(r) << 32);
        std::copy_n(row, row_words_, leaf.entries.data() + at + 1);
        placed.push_back(l);
        leaf.unsplittable = false;
        if (!leaf.pending) {
          pending_.push_back(l);
          leaf.pending = true;
        }
      }
    } catch (...) {  // out of memory: leave the tree as it was (Index::add drops the image)
      for (auto it = placed.rbegin(); it != placed.rend(); ++it) {
        std::vector<std::uint64_t>& e = leaves_[*it].entries;
        e.resize(e.size() - entry_words_);
      }
      throw;
    }
  }

 private:
  std::size_t size(const Leaf& leaf) const { return leaf.entries.size() / entry_words_; }

  void reset() {
    nodes_.assign(1, Node{});
    leaves_.clear();
    leaves_.emplace_back();
    pending_.clear();
  }

  // The leaf a row falls into.
  std::uint32_t route(const std::uint64_t* row) const {
    const Node* nodes = nodes_.data();
    const Node* n = nodes;
    while (n->bit != kLeafBit) n = nodes + n->child[bit_of(row, n->bit) ? 1 : 0];
    return n->child[0];
  }

  // Adds the ones per bit position over the rows [from, n) of `leaf` to counts[0, 64 R).
  void count_ones(const Leaf& leaf, std::size_t from, std::vector<std::uint32_t>& counts) const {
    std::vector<std::uint64_t> lanes(row_words_ * 8, 0);
    const std::size_t n = size(leaf);
    const std::uint64_t* e = leaf.entries.data();
    for (std::size_t i0 = from; i0 < n; i0 += kSpreadMaxAdds) {
      const std::size_t i1 = std::min(n, i0 + kSpreadMaxAdds);
      for (std::size_t i = i0; i < i1; ++i) spread_add(e + i * entry_words_ + 1, row_words_, lanes.data());
      spread_flush(lanes.data(), row_words_, counts.data());
    }
  }

  // Splits leaf l if a bit qualifies (else marks it unsplittable); children that again hold at least
  // `leaf` descriptors go onto `work`.
  void split(std::uint32_t l, std::vector<std::uint32_t>& work, std::vector<std::uint32_t>& counts,
             std::vector<std::uint8_t>& used) {
    const std::size_t n = size(leaves_[l]);
    {
      Leaf& leaf = leaves_[l];
      std::size_t from = 0;
      if (!leaf.ones.empty() && leaf.counted <= n) {
        counts = std::move(leaf.ones);
        from = leaf.counted;
      } else {
        counts.assign(row_words_ * 64, 0);
      }
      std::vector<std::uint32_t>().swap(leaf.ones);
      leaf.counted = 0;
      count_ones(leaf, from, counts);
    }
    // The bits used on the path: every entry of the leaf follows it, so route the first one.
    used.assign(counts.size(), 0);
    const std::uint64_t* first = leaves_[l].entries.data() + 1;
    for (const Node* p = nodes_.data(); p->bit != kLeafBit; p = nodes_.data() + p->child[bit_of(first, p->bit) ? 1 : 0])
      used[p->bit] = 1;
    // |0.5 - c/n| is |n - 2c| / 2n: the best bit has the least |n - 2c|, ties to the lowest index.
    std::uint64_t best_dev = std::numeric_limits<std::uint64_t>::max();
    std::uint32_t best = kLeafBit;
    for (std::size_t b = 0; b < counts.size(); ++b) {
      if (used[b] != 0) continue;
      const std::uint64_t c2 = 2 * std::uint64_t{counts[b]};
      const std::uint64_t dev = c2 > n ? c2 - n : n - c2;
      if (dev < best_dev) {
        best_dev = dev;
        best = static_cast<std::uint32_t>(b);
      }
    }
    if (best == kLeafBit || !(std::fabs(0.5 - static_cast<double>(counts[best]) / static_cast<double>(n)) < delta_)) {
      Leaf& leaf = leaves_[l];
      leaf.unsplittable = true;
      if (n >= kCacheCountsFrom) {
        leaf.ones = counts;
        leaf.counted = n;
      }
      return;
    }

    // Partition: the 0-side stays in leaf l (compacted in place), the 1-side moves to a new leaf.
    const auto l1 = static_cast<std::uint32_t>(leaves_.size());
    leaves_.emplace_back();
    Leaf& zero = leaves_[l];
    Leaf& one = leaves_[l1];
    const std::size_t ones = counts[best];
    one.entries.reserve(ones * entry_words_);
    std::uint64_t* e = zero.entries.data();
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t* src = e + i * entry_words_;
      if (bit_of(src + 1, best)) {
        one.entries.insert(one.entries.end(), src, src + entry_words_);
      } else {
        if (kept != i) std::memmove(e + kept * entry_words_, src, entry_words_ * sizeof(std::uint64_t));
        ++kept;
      }
    }
    zero.entries.resize(kept * entry_words_);
    zero.entries.shrink_to_fit();  // its capacity was sized for n entries; growth doubles it again

    const std::uint32_t parent = zero.node;
    const auto n0 = static_cast<std::uint32_t>(nodes_.size());
    nodes_.push_back({kLeafBit, {l, 0}});
    nodes_.push_back({kLeafBit, {l1, 0}});
    nodes_[parent].bit = best;
    nodes_[parent].child[0] = n0;
    nodes_[parent].child[1] = n0 + 1;
    zero.node = n0;
    one.node = n0 + 1;
    if (kept >= leaf_size_) work.push_back(l);
    if (ones >= leaf_size_) work.push_back(l1);
  }

  std::uint32_t leaf_size_;
  double delta_;
  std::size_t row_words_;
  std::size_t entry_words_;
  std::vector<Node> nodes_;
  std::vector<Leaf> leaves_;
  std::vector<std::uint32_t> pending_;  // leaves that received descriptors since the last train()
};

std::vector<Hit> HbstIndex::query(const ImageRecord& q, const QueryOptions& options) const {
  resolve_score(options.score);
  const BitMatrix rows = metric().pack(q);
  const std::size_t nq = rows.rows();
  const std::size_t limit = std::min(options.limit, images().size());
  if (nq == 0 || limit == 0) return {};

  thread_local Scratch s;
  s.votes.start(limit);
  const Metric& m = metric();
  const std::uint32_t threshold = options.threshold;
  for (std::size_t i = 0; i < nq; ++i) {
    const std::uint64_t* row = rows.row(i);
    const Leaf& leaf = leaves_[route(row)];
    const std::size_t n = size(leaf);
    if (n == 0) continue;
    if (s.dist.size() < n) s.dist.resize(n);
    const std::uint64_t* e = leaf.entries.data();
    std::uint32_t* dist = s.dist.data();
    m.many_to_many(row, 1, row_words_, e + 1, n, entry_words_, dist, s.part);
    s.votes.next_descriptor();
    for (std::size_t j = 0; j < n; ++j) {
      if (dist[j] > threshold) continue;
      const auto img = static_cast<std::uint32_t>(e[j * entry_words_]);
      if (img < limit) s.votes.vote(img);
    }
  }
  return s.votes.hits(nq);
}

std::uint64_t HbstIndex::memory_bytes() const {
  std::uint64_t bytes = nodes_.capacity() * sizeof(Node) + leaves_.capacity() * sizeof(Leaf) +
                        pending_.capacity() * sizeof(std::uint32_t);
  for (const Leaf& l : leaves_)
    bytes += l.entries.capacity() * sizeof(std::uint64_t) + l.ones.capacity() * sizeof(std::uint32_t);
  return bytes;
}

nlohmann::json HbstIndex::stats() const {
  // Leaf depths by a walk from the root (explicit stack).
  std::size_t max_depth = 0;
  std::vector<std::pair<std::uint32_t, std::size_t>> stack{{0, 0}};
  while (!stack.empty()) {
    const auto [n, d] = stack.back();
    stack.pop_back();
    if (nodes_[n].bit == kLeafBit) {
      max_depth = std::max(max_depth, d);
    } else {
      stack.emplace_back(nodes_[n].child[1], d + 1);
      stack.emplace_back(nodes_[n].child[0], d + 1);
    }
  }
  std::vector<std::size_t> sizes;
  sizes.reserve(leaves_.size());
  std::size_t unsplittable = 0, pending = 0;
  for (const Leaf& l : leaves_) {
    sizes.push_back(size(l));
    if (l.unsplittable) ++unsplittable;
    if (l.pending && size(l) >= leaf_size_) ++pending;  // what the next train() will check
  }
  std::sort(sizes.begin(), sizes.end());
  double sum = 0;
  for (std::size_t v : sizes) sum += static_cast<double>(v);
  const std::size_t k = sizes.size();
  const double median = k % 2 == 1 ? static_cast<double>(sizes[k / 2])
                                   : (static_cast<double>(sizes[k / 2 - 1]) + static_cast<double>(sizes[k / 2])) / 2.0;
  return {{"depth", max_depth},
          {"leaves", leaves_.size()},
          {"nodes", nodes_.size()},
          {"leaf_size",
           {{"min", sizes.front()}, {"median", median}, {"max", sizes.back()}, {"mean", sum / static_cast<double>(k)}}},
          {"unsplittable_leaves", unsplittable},
          {"pending_leaves", pending}};
}

void HbstIndex::save_payload(PayloadWriter& out) const {
  out.put(static_cast<std::uint32_t>(row_words_));
  out.put(static_cast<std::uint64_t>(nodes_.size()));
  std::vector<std::uint32_t> stack{0};
  while (!stack.empty()) {
    const Node& n = nodes_[stack.back()];
    stack.pop_back();
    if (n.bit == kLeafBit) {
      const Leaf& l = leaves_[n.child[0]];
      out.put(kKindLeaf);
      // "Splittable": a later insertion or train() should check it. Only a leaf found unsplittable
      // since its last insertion is 0.
      out.put(static_cast<std::uint8_t>(l.unsplittable ? 0 : 1));
      out.put(static_cast<std::uint32_t>(size(l)));
      out.write(l.entries.data(), l.entries.size() * sizeof(std::uint64_t));  // u32 image, u32 keypoint, R words
    } else {
      out.put(kKindSplit);
      out.put(n.bit);
      stack.push_back(n.child[1]);
      stack.push_back(n.child[0]);
    }
  }
}

void HbstIndex::load_payload(PayloadReader& in) {
  reset();
  const auto r = in.get<std::uint32_t>("hbst payload");
  if (r != row_words_)
    in.fail("hbst payload: row words " + std::to_string(r) + ", the layout needs " + std::to_string(row_words_));
  const auto m = in.get<std::uint64_t>("hbst payload");
  if (m == 0) in.fail("hbst payload: node count is 0");
  if (m > std::numeric_limits<std::uint32_t>::max())
    in.fail("hbst payload: node count " + std::to_string(m) + " out of range");

  const std::vector<ImageInfo>& table = images();
  const std::size_t bits = row_words_ * 64;
  // Valid bits per row word (padding must be zero).
  std::vector<std::uint64_t> valid(row_words_, 0);
  for (const Segment& g : metric().segments())
    for (std::uint32_t b = 0; b < g.bits; ++b) valid[g.word + b / 64] |= std::uint64_t{1} << (b % 64);

  struct Open {
    std::uint32_t node;
    int filled;  // children attached so far
  };
  std::vector<Open> stack;  // the split nodes on the path whose subtrees are being read
  std::vector<std::uint8_t> used(bits, 0);
  std::vector<std::uint64_t> per_image(table.size(), 0);
  std::uint64_t stored = 0;
  nodes_.clear();
  leaves_.clear();

  for (std::uint64_t k = 0; k < m; ++k) {
    const std::string where = "hbst payload: node " + std::to_string(k);
    const auto kind = in.get<std::uint8_t>(where);
    const auto index = static_cast<std::uint32_t>(nodes_.size());
    if (kind != kKindSplit && kind != kKindLeaf) in.fail(where + ": unknown node kind " + std::to_string(kind));
    // Attach the node to its parent's next free slot first, so that for every open split node on
    // the path the side being read is child[filled - 1].
    if (!stack.empty()) {
      Open& top = stack.back();
      nodes_[top.node].child[top.filled] = index;
      ++top.filled;
    }
    if (kind == kKindSplit) {
      const auto bit = in.get<std::uint32_t>(where);
      if (bit >= bits) in.fail(where + ": split bit " + std::to_string(bit) + " is not below " + std::to_string(bits));
      if (used[bit] != 0) in.fail(where + ": split bit " + std::to_string(bit) + " is used twice on one path");
      used[bit] = 1;
      nodes_.push_back({bit, {0, 0}});
    } else if (kind == kKindLeaf) {
      const auto flag = in.get<std::uint8_t>(where);
      if (flag > 1) in.fail(where + ": splittable flag " + std::to_string(flag) + " is neither 0 nor 1");
      const auto n = in.get<std::uint32_t>(where);
      if (stored + n > descriptors())
        in.fail(where + ": leaves hold more descriptors than the image table's " + std::to_string(descriptors()));
      const auto l = static_cast<std::uint32_t>(leaves_.size());
      leaves_.emplace_back();
      Leaf& leaf = leaves_.back();
      leaf.node = index;
      leaf.unsplittable = flag == 0;
      in.get_vector(leaf.entries, std::uint64_t{n} * entry_words_, where);
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint64_t* e = leaf.entries.data() + i * entry_words_;
        const auto img = static_cast<std::uint32_t>(e[0]);
        const auto kp = static_cast<std::uint32_t>(e[0] >> 32);
        const std::string what = where + " entry " + std::to_string(i);
        if (img >= table.size())
          in.fail(what + ": image position " + std::to_string(img) + " is not below " + std::to_string(table.size()));
        if (kp >= table[img].descriptors)
          in.fail(what + ": keypoint index " + std::to_string(kp) + " is not below image " + std::to_string(img) +
                  "'s descriptor count " + std::to_string(table[img].descriptors));
        for (std::size_t w = 0; w < row_words_; ++w)
          if ((e[1 + w] & ~valid[w]) != 0) in.fail(what + ": padding bits are set");
        for (const Open& o : stack)
          if (bit_of(e + 1, nodes_[o.node].bit) != (o.filled == 2))
            in.fail(what + ": descriptor does not follow the path to its leaf (bit " +
                    std::to_string(nodes_[o.node].bit) + ")");
        ++per_image[img];
      }
      stored += n;
      nodes_.push_back({kLeafBit, {l, 0}});
      if (flag == 1 && n >= leaf_size_) {  // added to but not trained when saved
        leaf.pending = true;
        pending_.push_back(l);
      }
    }
    if (kind == kKindSplit) {
      stack.push_back({index, 0});
    } else {
      while (!stack.empty() && stack.back().filled == 2) {
        used[nodes_[stack.back().node].bit] = 0;
        stack.pop_back();
      }
      if (stack.empty() && k + 1 != m)
        in.fail("hbst payload: the tree ends after " + std::to_string(k + 1) + " nodes, the payload declares " +
                std::to_string(m));
    }
  }
  if (!stack.empty()) in.fail("hbst payload: " + std::to_string(m) + " nodes do not complete the tree");

  for (std::size_t i = 0; i < table.size(); ++i)
    if (per_image[i] != table[i].descriptors)
      in.fail("hbst payload: image " + std::to_string(i) + " has " + std::to_string(per_image[i]) +
              " stored descriptors, the image table says " + std::to_string(table[i].descriptors));
  // Counts match and every keypoint index is in range; no duplicate means every descriptor exactly once.
  // (The bitmap is allocated only now, when its size is bounded by the entries actually read.)
  std::vector<std::uint64_t> offset(table.size() + 1, 0);
  for (std::size_t i = 0; i < table.size(); ++i) offset[i + 1] = offset[i] + table[i].descriptors;
  std::vector<bool> seen(static_cast<std::size_t>(offset.back()), false);
  for (const Leaf& l : leaves_)
    for (std::size_t i = 0; i < size(l); ++i) {
      const std::uint64_t word = l.entries[i * entry_words_];
      const std::uint64_t at = offset[static_cast<std::uint32_t>(word)] + (word >> 32);
      if (seen[at])
        in.fail("hbst payload: descriptor " + std::to_string(word >> 32) + " of image " +
                std::to_string(static_cast<std::uint32_t>(word)) + " is stored twice");
      seen[at] = true;
    }
}

}  // namespace

Method method() {
  Method m;
  m.name = "hbst";
  m.scores = {"matches"};
  m.summary = "Hamming binary search tree (Schlegel & Grisetti 2018): one leaf per query descriptor, approximate, fast";
  m.params = {
      {"leaf", Param::Type::integer, 50, 1, 1e9, false, "a leaf with at least this many descriptors is split", {}, {}},
      {"delta",
       Param::Type::real,
       0.1,
       0,
       0.5,
       true,
       "a split bit's fraction of ones f must satisfy |0.5 - f| < delta",
       {},
       {}},
  };
  m.create = [](const nlohmann::json& params, const Header& layout) -> std::unique_ptr<Index> {
    return std::make_unique<HbstIndex>(layout, static_cast<std::uint32_t>(params.at("leaf").get<std::int64_t>()),
                                       params.at("delta").get<double>());
  };
  return m;
}

}  // namespace vpr::search::hbst

#include "reference_vocabulary.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <sstream>
#include <stdexcept>

namespace vpr::bench {

namespace {

struct Node {
  std::size_t parent = 0;
  std::vector<std::uint64_t> centre;
  std::vector<std::uint32_t> members;  // rows (kept for leaves only)
  std::vector<std::size_t> children;
};

struct Reference {
  const std::uint64_t* rows;
  std::size_t R;
  ReferenceOptions opt;
  std::mt19937_64 rng;
  std::vector<Node> nodes;
  std::uint32_t most = 0;

  std::uint32_t dist(const std::uint64_t* a, const std::uint64_t* b) const {
    std::uint32_t d = 0;
    for (std::size_t w = 0; w < R; ++w) d += static_cast<std::uint32_t>(std::popcount(a[w] ^ b[w]));
    return d;
  }
  const std::uint64_t* row(std::uint32_t i) const { return rows + std::size_t{i} * R; }

  void add_child(std::size_t parent, std::vector<std::uint64_t> centre, std::vector<std::uint32_t> members,
                 std::uint32_t depth) {
    const std::size_t id = nodes.size();
    nodes.push_back(Node{parent, std::move(centre), std::move(members), {}});
    nodes[parent].children.push_back(id);
    split(id, depth);
  }

  // Clusters node `id` (at `depth`) and its subtree.
  void split(std::size_t id, std::uint32_t depth) {
    if (depth >= opt.levels || nodes[id].members.size() < 2) return;
    std::vector<std::uint32_t> members = std::move(nodes[id].members);
    nodes[id].members.clear();
    const std::size_t n = members.size(), k = opt.k;
    if (n <= k) {
      for (std::uint32_t m : members) add_child(id, std::vector<std::uint64_t>(row(m), row(m) + R), {m}, depth + 1);
      return;
    }
    // k-means++ seeding.
    std::vector<std::vector<std::uint64_t>> centres;
    const std::uint32_t first = members[rng() % n];
    centres.emplace_back(row(first), row(first) + R);
    std::vector<double> d2(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double d = dist(row(members[i]), centres[0].data());
      d2[i] = d * d;
    }
    while (centres.size() < k) {
      double total = 0;
      for (double v : d2) total += v;
      if (total == 0) break;
      const double r = std::uniform_real_distribution<double>(0, total)(rng);
      double acc = 0;
      std::size_t pick = n - 1;
      for (std::size_t i = 0; i < n; ++i) {
        acc += d2[i];
        if (r < acc) {
          pick = i;
          break;
        }
      }
      centres.emplace_back(row(members[pick]), row(members[pick]) + R);
      for (std::size_t i = 0; i < n; ++i) {
        const double d = dist(row(members[i]), centres.back().data());
        d2[i] = std::min(d2[i], d * d);
      }
    }
    // Lloyd to convergence.
    std::vector<std::uint32_t> a(n, std::numeric_limits<std::uint32_t>::max());
    std::uint32_t it = 0;
    for (;; ++it) {
      bool changed = false;
      for (std::size_t i = 0; i < n; ++i) {
        std::uint32_t best = std::numeric_limits<std::uint32_t>::max(), arg = 0;
        for (std::size_t j = 0; j < centres.size(); ++j) {
          const std::uint32_t d = dist(row(members[i]), centres[j].data());
          if (d < best) {
            best = d;
            arg = static_cast<std::uint32_t>(j);
          }
        }
        if (a[i] != arg) {
          a[i] = arg;
          changed = true;
        }
      }
      if (!changed || it >= opt.max_iterations) break;
      std::vector<std::vector<std::uint32_t>> ones(centres.size(), std::vector<std::uint32_t>(R * 64, 0));
      std::vector<std::size_t> size(centres.size(), 0);
      for (std::size_t i = 0; i < n; ++i) {
        ++size[a[i]];
        const std::uint64_t* x = row(members[i]);
        for (std::size_t b = 0; b < R * 64; ++b) ones[a[i]][b] += (x[b / 64] >> (b % 64)) & 1U;
      }
      for (std::size_t j = 0; j < centres.size(); ++j) {
        if (size[j] == 0) continue;  // an empty cluster keeps its centre
        std::fill(centres[j].begin(), centres[j].end(), 0);
        for (std::size_t b = 0; b < R * 64; ++b)
          if (2 * std::size_t{ones[j][b]} >= size[j]) centres[j][b / 64] |= std::uint64_t{1} << (b % 64);
      }
    }
    most = std::max(most, it);
    std::vector<std::vector<std::uint32_t>> groups(centres.size());
    for (std::size_t i = 0; i < n; ++i) groups[a[i]].push_back(members[i]);
    for (std::size_t j = 0; j < centres.size(); ++j)
      if (!groups[j].empty()) add_child(id, centres[j], std::move(groups[j]), depth + 1);
  }
};

}  // namespace

std::string reference_vocabulary_text(const std::uint64_t* rows, std::size_t n, std::size_t row_words,
                                      std::uint32_t bits, const std::vector<std::uint64_t>& offsets,
                                      const ReferenceOptions& options, std::uint32_t* most_iterations) {
  if (bits % 8 != 0 || bits > row_words * 64) throw std::runtime_error("reference vocabulary: bad descriptor width");
  Reference t{rows, row_words, options, std::mt19937_64(options.seed), {}, 0};
  t.nodes.push_back(Node{0, std::vector<std::uint64_t>(row_words, 0), {}, {}});
  t.nodes[0].members.resize(n);
  for (std::size_t i = 0; i < n; ++i) t.nodes[0].members[i] = static_cast<std::uint32_t>(i);
  t.split(0, 0);
  if (most_iterations != nullptr) *most_iterations = t.most;

  std::vector<std::uint32_t> image(n);
  std::size_t images = 0;
  for (std::size_t i = 0; i + 1 < offsets.size(); ++i) {
    if (offsets[i + 1] > offsets[i]) ++images;
    for (std::uint64_t r = offsets[i]; r < offsets[i + 1]; ++r) image[r] = static_cast<std::uint32_t>(i);
  }
  std::ostringstream out;
  out << options.k << ' ' << options.levels << " 0 0\n";  // L1 scoring, tf-idf weighting
  std::vector<std::size_t> line(t.nodes.size(), 0);       // the node's number in the file (the root is 0)
  std::size_t next = 1;
  char buf[40];
  // Breadth-first, so every parent precedes its children.
  std::vector<std::size_t> order{0};
  for (std::size_t q = 0; q < order.size(); ++q)
    for (std::size_t c : t.nodes[order[q]].children) order.push_back(c);
  for (std::size_t q = 1; q < order.size(); ++q) {
    const Node& node = t.nodes[order[q]];
    line[order[q]] = next++;
    double weight = 0;
    if (node.children.empty()) {
      std::vector<std::uint32_t> seen;
      for (std::uint32_t m : node.members) seen.push_back(image[m]);
      std::sort(seen.begin(), seen.end());
      const auto ni = static_cast<double>(std::unique(seen.begin(), seen.end()) - seen.begin());
      weight = std::log(static_cast<double>(images) / ni);
    }
    out << line[node.parent] << ' ' << (node.children.empty() ? 1 : 0);
    for (std::uint32_t b = 0; b < bits / 8; ++b) out << ' ' << ((node.centre[b / 8] >> (8 * (b % 8))) & 0xFFU);
    std::snprintf(buf, sizeof buf, "%.17g", weight);
    out << ' ' << buf << '\n';
  }
  return out.str();
}

}  // namespace vpr::bench

// The two ways vpr-query ranks (docs/vpr-query.md): the queries of a descriptor set against a built
// index, and the paper's incremental protocol over one sequence (KITTI: query each image against the
// earlier ones, then add it, then train). The tool writes the answers; these functions are what the
// Python bindings and the tests call.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/descriptor_io.hpp>
#include <vpr/search/index.hpp>

namespace vpr::search {

// One query's answer: its hits ranked by rank_hits (at most RankOptions::top), in input order.
struct Answer {
  ImageRecord query;
  std::size_t position = 0;  // of the record in the input (counting the records `every` skips)
  std::vector<Hit> hits;
  double seconds = 0;  // the query's time (incremental: query, add and train)
};
// Called once per query, in input order, on the calling thread.
using AnswerFn = std::function<void(const Answer&)>;

struct RankOptions {
  QueryOptions query;    // threshold, score, limit, and threads inside one query
  std::size_t top = 0;   // keep the `top` best hits (0 = every image that scored)
  unsigned threads = 1;  // rank_queries: queries at a time; above 1, each query runs on one thread
};

// The options of vpr-query and of Python's queries: the match threshold `threshold`, or without one
// threshold_from_ratio(ratio) of the queries' augmented length; the score named `score` ("" = the
// index's default, Index::resolve_score); `threads` across queries and inside one.
RankOptions rank_options(const Index& index, const Header& queries, std::optional<std::uint32_t> threshold,
                         double ratio, const std::string& score, unsigned threads, std::size_t top);

// Every record of `queries` against `index` (which answers from several threads at once), read,
// ranked and answered in input order. Returns the number of queries.
std::uint64_t rank_queries(io::DescriptorReader& queries, const Index& index, const RankOptions& options,
                           const AnswerFn& answer);

struct IncrementalOptions {
  std::size_t every = 1;    // process every N-th record of the sequence (UsageError for 0)
  std::size_t min_gap = 0;  // score only images at least min_gap sequence positions earlier
};

// The incremental protocol on `sequence`, building `index` (empty, of the sequence's layout): each
// processed record is queried against the indexed images at least min_gap positions before it,
// then added, then the index is trained. One query at a time (each needs the images before it),
// with options.query.threads inside; options.threads and options.query.limit are not used.
// Returns the number of queries.
std::uint64_t rank_incremental(io::DescriptorReader& sequence, Index& index, const RankOptions& options,
                               const IncrementalOptions& incremental, const AnswerFn& answer);

// What a ranking's `#!` metadata says of the run that made it (formats/ranking.md sec. 4).
struct RankingRun {
  bool incremental = false;
  IncrementalOptions incremental_options;                // with incremental: "every", "min_gap"
  std::string index;                                     // without: the index file's name ("index")
  nlohmann::json index_info = nlohmann::json::object();  // the index file's info ("build_seconds")
  std::string label;                                     // "label" if not empty
  nlohmann::json shard;  // a shard's index: its ShardInfo (formats/index.md sec. 2.1) as "shard"; null = none
  std::vector<ProvenanceEntry> entries;  // this run's, appended to the queries' history
};

// The `#!` metadata (formats/ranking.md sec. 4): what a sweep or a legend needs of the queries'
// layout (descriptor, bits, cues, weights, lambda), the method and query options, the protocol and
// the history.
nlohmann::json ranking_metadata(const Index& index, const Header& queries, const QueryOptions& options,
                                const RankingRun& run);

}  // namespace vpr::search

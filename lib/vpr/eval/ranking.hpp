// The ranking TSV that vpr-query writes (formats/ranking.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vpr::io {
class ByteSource;
}

namespace vpr::eval {

struct RankedItem {
  std::size_t rank = 0;
  std::string reference;
  double score = 0;
  std::uint64_t matches = 0;
};

struct QueryResult {
  std::string query;
  std::vector<RankedItem> items;  // sorted by rank
  double seconds = 0;             // the query's time (formats/ranking.md sec. 3)
};

// One query's ranking lines from its ranked hits, best first: `hits` of any type with `image` (a
// position in `images`), `score` and `matches`, `images` of any type with `name` (search::Hit and
// search::Index::images()). A template, so that eval names no type of search, its sibling module.
template <class Hits, class Images>
QueryResult query_result(std::string query, double seconds, const Hits& hits, const Images& images) {
  QueryResult result{std::move(query), {}, seconds};
  result.items.reserve(hits.size());
  for (std::size_t r = 0; r < hits.size(); ++r)
    result.items.push_back({r, images[hits[r].image].name, hits[r].score, hits[r].matches});
  return result;
}

struct Ranking {
  std::string path;
  nlohmann::json meta = nlohmann::json::object();  // the `#!` lines, then the `#=` lines, merged (provenance)
  std::vector<QueryResult> queries;                // in order of first appearance
  std::size_t lines = 0;                           // data lines read
  bool timed = true;                               // the ranking has a `seconds` column
};

// Reads formats/ranking.md 1.x, line by line within the format's line limit. Throws
// FormatError("file: line N: ...") for malformed lines, invalid names, a rank or a reference given
// twice for a query, or a query whose lines are not contiguous; TruncatedError for a cut last line.
Ranking read_ranking(const std::string& path);
Ranking parse_ranking(const std::string& text, const std::string& name);

// The same reader, one query at a time (vpr-verify streams a ranking as vpr-query writes it): the
// metadata and column header are read on construction, then next() returns each query's lines as
// soon as the first line of the following query (or the end) arrives, with the same checks and
// errors as read_ranking (a query whose lines are not contiguous fails when it comes back).
class RankingReader {
 public:
  explicit RankingReader(const std::string& path);  // "-" = stdin
  explicit RankingReader(std::unique_ptr<io::ByteSource> source);
  ~RankingReader();
  RankingReader(const RankingReader&) = delete;
  RankingReader& operator=(const RankingReader&) = delete;

  const std::string& name() const;
  const nlohmann::json& meta() const { return meta_; }
  // The `#=` summary lines after the data (formats/ranking.md sec. 1), merged: complete once next()
  // has returned false.
  const nlohmann::json& summary() const { return summary_; }
  bool timed() const { return timed_; }
  std::size_t lines() const { return lines_; }  // data lines read so far
  // The next query (items sorted by rank); false at the end of the ranking.
  bool next(QueryResult& out);

  // Opens `path` as read_ranking does: IoError for a folder or a file that cannot be opened.
  static std::unique_ptr<io::ByteSource> open_source(const std::string& path);

 private:
  struct State;
  std::unique_ptr<State> state_;
  nlohmann::json meta_ = nlohmann::json::object();
  nlohmann::json summary_ = nlohmann::json::object();
  bool timed_ = true;
  std::size_t lines_ = 0;
};

// Writing (vpr-query): the start of a ranking, one `#!` line with `meta` and the column header
// (sec. 1), then the data lines of each query as it finishes (sec. 2, 3): its items in rank order,
// or one line with reference `-` if it has none. Numbers are written in their shortest round-trip form.
std::string ranking_preamble(const nlohmann::json& meta);
std::string ranking_lines(const QueryResult& result);
// The `#=` summary line written after the last query (sec. 1): what is known only once every query
// has streamed by (vpr-query's `queries_digest`).
std::string ranking_summary(const nlohmann::json& summary);

}  // namespace vpr::eval

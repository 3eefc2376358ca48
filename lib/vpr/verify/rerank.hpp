// Re-ranking a ranking by geometric verification (docs/vpr-verify.md, formats/ranking.md): the
// query and database sets loaded by name, each query's top references re-scored by verify_pair,
// the pairs below a minimum inlier count dropped, the rest sorted and renumbered, and the
// metadata of the verified ranking. vpr-verify and the Python module's vpr.verify call these.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/descriptor_io.hpp>
#include <vpr/verify/verify.hpp>

namespace vpr::verify {

// One descriptor set in memory, its records by name: of each, what verification uses (name, size
// and keypoints) and its descriptors packed for the matcher, which replace the stored ones.
struct Images {
  std::string name;  // of the file, for messages
  std::vector<ImageRecord> records;
  std::vector<BitMatrix> rows;
  std::unordered_map<std::string, std::size_t> by_name;

  // The index of `image`; FormatError "<ranking>: <role> image '<image>' is not in <name>" otherwise.
  std::size_t find(const std::string& image, const std::string& ranking, const char* role) const;
};

// The query and database sets of a verification with the matcher of their common layout.
struct Sets {
  Matcher matcher;
  Images queries;
  std::optional<Images> other;  // the database, when it is not the query set itself
  const Images& database() const { return other ? *other : queries; }
};

// Reads both sets, each record packed as it is read. Both layouts are checked before any record is
// read (FormatError naming both files if they differ); `database` null: the database is the query
// set. Names must be unique within a set (FormatError naming the record).
Sets load_sets(io::DescriptorReader& queries, io::DescriptorReader* database, bool with_cues);
// The same by file name ("-" = stdin); a database named as the queries is read once, from Q's file.
Sets load_sets(const std::string& queries, const std::string& database, bool with_cues);

struct RerankOptions {
  Options pair;                   // matching, model, score and seed of every pair
  std::size_t top = 10;           // verify the first `top` references of each query (0 = all)
  std::uint64_t min_inliers = 0;  // drop references with fewer inliers
  unsigned threads = 1;           // queries verified in parallel; the output does not depend on it
};

// The options in the form vpr-verify and vpr.verify take them (docs/vpr-verify.md).
struct Request {
  std::size_t top = 10;
  std::string model = "fundamental", estimator = "usac";
  std::optional<std::uint32_t> threshold;  // none: floor(threshold_ratio x the matcher's distance_bits())
  double threshold_ratio = 0.1;
  double ratio = 0;
  bool with_cues = false;
  double inlier_px = 2.0, confidence = 0.99;
  int max_iterations = 500;
  std::string camera;  // "fx,fy,cx,cy" or empty
  std::string score = "inliers";
  std::uint64_t min_inliers = 0, seed = 0;
  unsigned threads = 1;
};
// Every option parsed and checked but the threshold, which needs the sets' layout (UsageError
// naming the tool's option: --model, --camera, --ratio, ...): usage fails before any set is read.
RerankOptions rerank_options(const Request& request);
// The match threshold of `request` for `matcher`'s layout (UsageError for a ratio out of range).
std::uint32_t match_threshold(const Request& request, const Matcher& matcher);

// The `verify` object of the verified ranking's metadata: every option, the sets' names.
nlohmann::json rerank_params(const RerankOptions& options, const Sets& sets);
// The verified ranking's metadata: the input's, with `verify` = params, `label` if not empty, and
// `history` (an array, started if absent) ending with `entry` if given.
nlohmann::json rerank_meta(nlohmann::json input, const nlohmann::json& params, const std::string& label,
                           const std::optional<ProvenanceEntry>& entry);

struct RerankStats {
  std::uint64_t queries = 0, pairs = 0, kept = 0;  // queries written, pairs verified, references kept
};

// Reads `ranking` query by query and gives `write` each query re-scored, in input order: its first
// `top` references verified against the query (verify_pair), those with fewer than min_inliers
// inliers dropped, the rest best verified score first (ties keep the input's order), ranks
// renumbered from 0, matches = inliers, seconds = the input's plus verification's. A query or
// reference absent from its set fails (FormatError naming the ranking and the set), as does the
// ranking itself (read_ranking's errors). `progress`, if given, is called after each query written.
RerankStats rerank(eval::RankingReader& ranking, const Sets& sets, const RerankOptions& options,
                   const std::function<void(const eval::QueryResult&)>& write,
                   const std::function<void(const RerankStats&)>& progress = {});

}  // namespace vpr::verify

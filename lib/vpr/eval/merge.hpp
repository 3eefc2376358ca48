// Merging the rankings of all shards of a database into the ranking of the whole database
// (formats/ranking.md sec. 4, formats/index.md sec. 2.1; the tool: docs/vpr-merge.md).
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/eval/ranking.hpp>

namespace vpr::eval {

// The metadata keys whose values must be equal in every shard's ranking: everything that changes
// what a score means or which references a list holds (formats/ranking.md sec. 4).
const std::vector<std::string>& merge_compared_keys();

// Checks that `inputs` are the rankings of every shard of one database exactly once, made alike
// (their `shard` objects, ShardInfo::from_json, with content digests that agree; the keys of
// merge_compared_keys()), then reads them query by query, in step, and
// gives `write` each merged query in order: the union of the shards' references, best score first,
// ties by shard then by the shard's rank (= by database position), ranks renumbered, the first
// `top` (0 = all; the shards' own `top`, if lower or `top` is 0, since a shard's cut-off references
// are not in its ranking). A query whose references break the shard rules (more than its shard's
// block holds, one reference in two shards) fails, and so do query sets whose `queries_digest` (the `#=`
// summary, or the metadata) differ or is absent, checked after the last query. Returns the merged metadata (sec. 4's `merged`,
// the shards' `build_seconds` summed, `top`; no history entry). Throws FormatError naming the files.
nlohmann::json merge_rankings(std::vector<std::unique_ptr<RankingReader>>& inputs, std::size_t top,
                              const std::function<void(const QueryResult&)>& write);

}  // namespace vpr::eval

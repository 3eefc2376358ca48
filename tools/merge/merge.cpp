// vpr-merge: the rankings of all shards of a database, merged into the ranking of the whole database
// (docs/vpr-merge.md; the checks and the merge: eval::merge_rankings).
#include "merge.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/eval/merge.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::tools {

int RunMerge(int argc, char** argv) {
  cli::Tool tool("vpr-merge",
                 "Merge the rankings of all shards of a database (vpr-query on each shard index of vpr-index)\n"
                 "into the ranking of the whole database, query by query (formats/ranking.md).");
  std::vector<std::string> inputs;
  std::size_t top = 0;
  auto& app = tool.app();
  app.add_option("rankings", inputs, "the rankings of every shard, once each, in any order ('-' = stdin for one)")
      ->required();
  app.add_option("-k,--top", top,
                 "write only the K best references per query after merging (0 = all; at most the shards' own --top)")
      ->capture_default_str();
  app.add_option("-o,--output", tool.common().output, "merged ranking TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    if (std::count(inputs.begin(), inputs.end(), "-") > 1) throw UsageError("only one ranking can come from stdin");
    std::vector<std::unique_ptr<eval::RankingReader>> readers;
    for (const std::string& path : inputs) readers.push_back(std::make_unique<eval::RankingReader>(path));

    // The merged lines are held (the metadata, written first, holds the shards' time sums) and
    // written at the end, all or nothing.
    const auto start = std::chrono::steady_clock::now();
    std::string body;
    std::uint64_t queries = 0, pairs = 0;
    auto bar = tool.progress("vpr-merge", "queries");
    nlohmann::json meta = eval::merge_rankings(readers, top, [&](const eval::QueryResult& merged) {
      pairs += merged.items.size();
      body += eval::ranking_lines(merged);
      bar.update(++queries, std::nullopt);
    });
    bar.finish();
    if (!tool.common().no_history) {
      if (!meta.contains("history") || !meta["history"].is_array()) meta["history"] = nlohmann::json::array();
      meta["history"].push_back(to_json(tool.provenance({{"inputs", meta["merged"]["inputs"]}, {"top", top}})));
    }
    io::OutputSet outputs;  // all or nothing: nothing appears when any input fails
    outputs.write(tool.common().output, eval::ranking_preamble(meta) + body);
    outputs.commit();
    const double seconds = seconds_since(start);
    char line[200];
    std::snprintf(line, sizeof line, "%zu shards, %llu queries, %llu pairs merged in %.2f s", readers.size(),
                  static_cast<unsigned long long>(queries), static_cast<unsigned long long>(pairs), seconds);
    tool.info(line);
  });
}

}  // namespace vpr::tools

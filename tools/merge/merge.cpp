// vpr-merge: the rankings of all shards of a database, merged into the ranking of the whole database
// (docs/vpr-merge.md, formats/ranking.md sec. 4, formats/index.md sec. 2.1).
#include "merge.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <map>
#include <memory>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::tools {

namespace {

// The metadata keys that must agree between the shards of one run: the database, the queries'
// layout, the method and the query options.
const char* const kSameKeys[] = {"descriptor", "bits",  "augmented_bits", "cues",    "weights",
                                 "method",     "score", "threshold",      "protocol"};

struct Shard {
  std::unique_ptr<eval::RankingReader> reader;
  std::uint64_t index = 0;
  double build_seconds = 0;
  double query_seconds = 0;  // the sum of its queries' seconds
};

// The shard object of a ranking's metadata (formats/index.md sec. 2.1), checked.
nlohmann::json shard_of(const eval::RankingReader& r) {
  const nlohmann::json& m = r.meta();
  const auto it = m.find("shard");
  const bool ok = it != m.end() && it->is_object() && it->value("count", nlohmann::json()).is_number_unsigned() &&
                  it->value("index", nlohmann::json()).is_number_unsigned() &&
                  it->value("images", nlohmann::json()).is_number_unsigned() &&
                  it->value("digest", nlohmann::json()).is_string();
  if (!ok)
    throw FormatError(r.name() +
                      ": not the ranking of a shard (its metadata has no 'shard' object; vpr-query writes one for an "
                      "index built with vpr-index --shard or --shards)");
  if ((*it)["index"].get<std::uint64_t>() >= (*it)["count"].get<std::uint64_t>())
    throw FormatError(r.name() + ": shard " + (*it)["index"].dump() + " of " + (*it)["count"].dump() +
                      " does not exist");
  return *it;
}

std::string describe(const nlohmann::json& shard) {
  return "shard " + shard["index"].dump() + " of " + shard["count"].dump() + " of a database of " +
         shard["images"].dump() + " images with digest " + shard["digest"].get<std::string>();
}

// Every shard of one database exactly once, of one layout, method and query options; sorted by shard.
void check_shards(std::vector<Shard>& shards) {
  const eval::RankingReader& first = *shards.front().reader;
  const nlohmann::json s0 = shard_of(first);
  std::map<std::uint64_t, std::string> seen;
  for (Shard& s : shards) {
    const eval::RankingReader& r = *s.reader;
    const nlohmann::json sh = shard_of(r);
    s.index = sh["index"].get<std::uint64_t>();
    if (sh["count"] != s0["count"] || sh["images"] != s0["images"] || sh["digest"] != s0["digest"])
      throw FormatError(r.name() + ": " + describe(sh) + ", but " + first.name() + " is " + describe(s0) +
                        " (shards of different databases or shard counts)");
    for (const char* key : kSameKeys)
      if (r.meta().value(key, nlohmann::json()) != first.meta().value(key, nlohmann::json()))
        throw FormatError(r.name() + ": " + key + " " + r.meta().value(key, nlohmann::json()).dump() +
                          " differs from " + first.name() + "'s " + first.meta().value(key, nlohmann::json()).dump() +
                          " (the shards must be queried alike)");
    if (const auto [at, fresh] = seen.emplace(s.index, r.name()); !fresh)
      throw FormatError(r.name() + ": shard " + std::to_string(s.index) + " given twice (also " + at->second + ")");
    const nlohmann::json build = r.meta().value("build_seconds", nlohmann::json(0));
    s.build_seconds = build.is_number() ? build.get<double>() : 0.0;
  }
  const auto count = s0["count"].get<std::uint64_t>();
  for (std::uint64_t i = 0; i < count; ++i)
    if (seen.count(i) == 0)
      throw FormatError("shard " + std::to_string(i) + " of " + std::to_string(count) + " is missing (given: " +
                        std::to_string(shards.size()) + " rankings, the first " + first.name() + ")");
  std::sort(shards.begin(), shards.end(), [](const Shard& a, const Shard& b) { return a.index < b.index; });
}

// One merged query: the union of the shards' items, best score first, ties by shard then by the
// shard's rank (= by database position, formats/index.md sec. 2.1), ranks renumbered, the first `top`.
eval::QueryResult merge_query(std::vector<eval::QueryResult>& parts, std::size_t top) {
  struct Item {
    eval::RankedItem* item;
    std::size_t shard;
  };
  std::vector<Item> all;
  eval::QueryResult out{parts.front().query, {}, 0};
  for (std::size_t s = 0; s < parts.size(); ++s) {
    out.seconds += parts[s].seconds;
    for (eval::RankedItem& item : parts[s].items) all.push_back({&item, s});
  }
  std::stable_sort(all.begin(), all.end(), [](const Item& a, const Item& b) {
    if (a.item->score != b.item->score) return a.item->score > b.item->score;
    if (a.shard != b.shard) return a.shard < b.shard;
    return a.item->rank < b.item->rank;
  });
  if (top > 0 && all.size() > top) all.resize(top);
  for (std::size_t r = 0; r < all.size(); ++r)
    out.items.push_back({r, std::move(all[r].item->reference), all[r].item->score, all[r].item->matches});
  return out;
}

}  // namespace

int RunMerge(int argc, char** argv) {
  cli::Tool tool("vpr-merge",
                 "Merge the rankings of all shards of a database (vpr-query on each shard index of vpr-index)\n"
                 "into the ranking of the whole database, query by query (formats/ranking.md).");
  std::vector<std::string> inputs;
  std::size_t top = 0;
  auto& app = tool.app();
  app.add_option("rankings", inputs, "the rankings of every shard, once each, in any order ('-' = stdin for one)")
      ->required();
  app.add_option("-k,--top", top, "write only the K best references per query after merging (0 = all)")
      ->capture_default_str();
  app.add_option("-o,--output", tool.common().output, "merged ranking TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    if (std::count(inputs.begin(), inputs.end(), "-") > 1) throw UsageError("only one ranking can come from stdin");
    std::vector<Shard> shards;
    for (const std::string& path : inputs) shards.push_back({std::make_unique<eval::RankingReader>(path)});
    check_shards(shards);

    // The inputs are read query by query, in step; the merged lines are held (the metadata, written
    // first, holds the shards' time sums) and written at the end, all or nothing.
    const auto start = std::chrono::steady_clock::now();
    std::string body;
    std::uint64_t queries = 0, pairs = 0;
    std::vector<eval::QueryResult> parts(shards.size());
    auto bar = tool.progress("vpr-merge", "queries");
    for (;;) {
      std::vector<bool> ended(shards.size());
      for (std::size_t s = 0; s < shards.size(); ++s) ended[s] = !shards[s].reader->next(parts[s]);
      const auto done = static_cast<std::size_t>(std::count(ended.begin(), ended.end(), true));
      if (done == shards.size()) break;
      if (done > 0) {
        const auto short_one = static_cast<std::size_t>(std::find(ended.begin(), ended.end(), true) - ended.begin());
        const auto long_one = static_cast<std::size_t>(std::find(ended.begin(), ended.end(), false) - ended.begin());
        throw FormatError(shards[short_one].reader->name() + " ends after " + std::to_string(queries) + " queries, " +
                          shards[long_one].reader->name() +
                          " has more (the shards must be queried with the same queries)");
      }
      const eval::RankingReader& r0 = *shards.front().reader;
      for (std::size_t s = 0; s < shards.size(); ++s) {
        const eval::RankingReader& r = *shards[s].reader;
        if (parts[s].query != parts.front().query)
          throw FormatError(r.name() + ": query " + std::to_string(queries) + " is '" + parts[s].query + "', " +
                            r0.name() + "'s is '" + parts.front().query +
                            "' (the shards must be queried with the same queries in the same order)");
        shards[s].query_seconds += parts[s].seconds;
      }
      const eval::QueryResult merged = merge_query(parts, top);
      pairs += merged.items.size();
      body += eval::ranking_lines(merged);
      bar.update(++queries, std::nullopt);
    }
    bar.finish();

    const eval::RankingReader& r0 = *shards.front().reader;
    nlohmann::json meta = r0.meta();
    const nlohmann::json s0 = meta["shard"];
    meta.erase("shard");
    meta.erase("index");
    nlohmann::json names = nlohmann::json::array(), indexes = nlohmann::json::array(), builds = nlohmann::json::array(),
                   query_seconds = nlohmann::json::array();
    double build = 0, parallel = 0;
    for (const Shard& s : shards) {
      names.push_back(s.reader->name());
      indexes.push_back(s.reader->meta().value("index", nlohmann::json()));
      builds.push_back(s.build_seconds);
      query_seconds.push_back(s.query_seconds);
      build += s.build_seconds;
      parallel = std::max(parallel, s.build_seconds + s.query_seconds);
    }
    meta["build_seconds"] = build;
    meta["merged"] = {{"shards", s0["count"]},
                      {"images", s0["images"]},
                      {"digest", s0["digest"]},
                      {"inputs", names},
                      {"index", indexes},
                      {"build_seconds", builds},
                      {"query_seconds", query_seconds},
                      {"parallel_seconds", parallel}};
    if (!tool.common().no_history) {
      if (!meta.contains("history") || !meta["history"].is_array()) meta["history"] = nlohmann::json::array();
      meta["history"].push_back(to_json(tool.provenance({{"inputs", names}, {"top", top}})));
    }
    io::OutputSet outputs;  // all or nothing: nothing appears when any input fails
    outputs.write(tool.common().output, eval::ranking_preamble(meta) + body);
    outputs.commit();
    const double seconds = seconds_since(start);
    char line[200];
    std::snprintf(line, sizeof line, "%zu shards, %llu queries, %llu pairs merged in %.2f s", shards.size(),
                  static_cast<unsigned long long>(queries), static_cast<unsigned long long>(pairs), seconds);
    tool.info(line);
  });
}

}  // namespace vpr::tools

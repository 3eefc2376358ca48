// formats/ranking.md sec. 4 (merged rankings), formats/index.md sec. 2.1 (the shard rules).
#include <vpr/eval/merge.hpp>

#include <algorithm>
#include <map>
#include <unordered_map>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/shard.hpp>

namespace vpr::eval {

namespace {

struct Shard {
  RankingReader* reader = nullptr;
  ShardInfo info;
  std::size_t limit = 0;  // the references one query may have: the block's image count
  double build_seconds = 0;
  double query_seconds = 0;  // the sum of its queries' seconds
};

std::string describe(const ShardInfo& s) {
  return "shard " + std::to_string(s.index) + " of " + std::to_string(s.count) + " of a database of " +
         std::to_string(s.images) + " images with digest " + s.digest + " and content digest " + s.content;
}

Shard shard_of(RankingReader& r) {
  const nlohmann::json& m = r.meta();
  if (!m.contains("shard"))
    throw FormatError(r.name() +
                      ": not the ranking of a shard (its metadata has no 'shard' object; vpr-query writes one for the "
                      "index of one shard of a database split into 2 or more, vpr-index --shard I/N or --shards N "
                      "with N >= 2; the ranking of a whole database needs no merge)");
  Shard s{&r, ShardInfo::from_json(m["shard"], r.name() + ": metadata")};
  if (s.info.content.empty())
    throw FormatError(r.name() +
                      ": its shard has no content digest (an index written before index format 1.4): the names "
                      "alone cannot tell two databases apart; build the shards again with vpr-index");
  s.limit = s.info.block_images();
  const nlohmann::json build = m.value("build_seconds", nlohmann::json(0));
  s.build_seconds = build.is_number() ? build.get<double>() : 0.0;
  return s;
}

// The value of `key` that must agree across shards: `verify` without the paths of the sets it read
// (the same sets may lie at other paths on the nodes that verified the shards).
nlohmann::json compared(const nlohmann::json& meta, const std::string& key) {
  nlohmann::json v = meta.value(key, nlohmann::json());
  if (key == "verify" && v.is_object()) {
    v.erase("queries");
    v.erase("database");
  }
  return v;
}

// Every shard of one database exactly once, of one layout, method and query options; sorted by shard.
std::vector<Shard> check_shards(std::vector<std::unique_ptr<RankingReader>>& inputs) {
  if (inputs.empty()) throw UsageError("no ranking to merge");
  std::vector<Shard> shards;
  for (const auto& r : inputs) shards.push_back(shard_of(*r));
  const Shard& s0 = shards.front();
  const RankingReader& first = *s0.reader;
  std::map<std::uint64_t, std::string> seen;
  for (const Shard& s : shards) {
    const RankingReader& r = *s.reader;
    const ShardInfo& a = s.info;
    const ShardInfo& b = s0.info;
    if (a.count != b.count || a.images != b.images || a.digest != b.digest || a.content != b.content)
      throw FormatError(r.name() + ": " + describe(a) + ", but " + first.name() + " is " + describe(b) +
                        " (shards of different databases or shard counts)");
    for (const std::string& key : merge_compared_keys()) {
      const nlohmann::json mine = compared(r.meta(), key), theirs = compared(first.meta(), key);
      if (mine != theirs)
        throw FormatError(r.name() + ": " + key + " " + (mine.is_null() ? "(absent)" : printable(mine.dump())) +
                          " differs from " + first.name() + "'s " +
                          (theirs.is_null() ? "(absent)" : printable(theirs.dump())) +
                          " (the shards must be queried, cut and verified alike)");
    }
    if (const auto [at, fresh] = seen.emplace(a.index, r.name()); !fresh)
      throw FormatError(r.name() + ": shard " + std::to_string(a.index) + " given twice (also " + at->second + ")");
  }
  const std::uint64_t count = s0.info.count;
  for (std::uint64_t i = 0; i < count; ++i)
    if (seen.count(i) == 0)
      throw FormatError("shard " + std::to_string(i) + " of " + std::to_string(count) + " is missing (given: " +
                        std::to_string(shards.size()) + " rankings, the first " + first.name() + ")");
  std::sort(shards.begin(), shards.end(), [](const Shard& a, const Shard& b) { return a.info.index < b.info.index; });
  return shards;
}

// The shard rules on one query's parts: no more references than a shard's block holds, none in two shards.
void check_references(const std::vector<Shard>& shards, const std::vector<QueryResult>& parts) {
  std::unordered_map<std::string_view, std::size_t> owner;
  for (std::size_t s = 0; s < shards.size(); ++s) {
    const std::string& name = shards[s].reader->name();
    if (parts[s].items.size() > shards[s].limit)
      throw FormatError(name + ": query '" + printable(parts[s].query) + "' has " +
                        std::to_string(parts[s].items.size()) + " references, more than the " +
                        std::to_string(shards[s].limit) + " images of " + describe(shards[s].info));
    for (const RankedItem& item : parts[s].items)
      if (const auto [at, fresh] = owner.emplace(item.reference, s); !fresh)
        throw FormatError(name + ": query '" + printable(parts[s].query) + "': reference '" +
                          printable(item.reference) + "' is also ranked by " + shards[at->second].reader->name() +
                          " (shard " + std::to_string(shards[at->second].info.index) +
                          "): an image belongs to one shard's block, so the rankings' shard metadata does not match "
                          "their contents");
  }
}

// One merged query: the union of the shards' items, best score first, ties by shard then by the
// shard's rank (= by database position, formats/index.md sec. 2.1), ranks renumbered, the first `top`.
QueryResult merge_query(std::vector<QueryResult>& parts, std::size_t top) {
  struct Item {
    RankedItem* item;
    std::size_t shard;
  };
  std::vector<Item> all;
  QueryResult out{parts.front().query, {}, 0};
  for (std::size_t s = 0; s < parts.size(); ++s) {
    out.seconds += parts[s].seconds;
    for (RankedItem& item : parts[s].items) all.push_back({&item, s});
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

const std::vector<std::string>& merge_compared_keys() {
  static const std::vector<std::string> keys = {"descriptor", "bits",   "augmented_bits", "cues",
                                                "weights",    "method", "score",          "threshold",
                                                "protocol",   "top",    "verify"};
  return keys;
}

nlohmann::json merge_rankings(std::vector<std::unique_ptr<RankingReader>>& inputs, std::size_t top,
                              const std::function<void(const QueryResult&)>& write) {
  std::vector<Shard> shards = check_shards(inputs);
  const nlohmann::json shard_top = shards.front().reader->meta().value("top", nlohmann::json(0));
  if (shard_top.is_number_unsigned() && shard_top.get<std::size_t>() > 0 &&
      (top == 0 || top > shard_top.get<std::size_t>()))
    top = shard_top.get<std::size_t>();

  std::uint64_t queries = 0;
  std::vector<QueryResult> parts(shards.size());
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
    for (std::size_t s = 0; s < shards.size(); ++s) {
      if (parts[s].query != parts.front().query)
        throw FormatError(shards[s].reader->name() + ": query " + std::to_string(queries) + " is '" +
                          printable(parts[s].query) + "', " + shards.front().reader->name() + "'s is '" +
                          printable(parts.front().query) +
                          "' (the shards must be queried with the same queries in the same order)");
      shards[s].query_seconds += parts[s].seconds;
    }
    check_references(shards, parts);
    write(merge_query(parts, top));
    ++queries;
  }

  // The query sets' content, known once each shard's queries have streamed by (the `#=` summary
  // that vpr-query writes, or the metadata of a ranking written again whole).
  const auto queries_digest = [](const Shard& s) {
    const nlohmann::json& summary = s.reader->summary();
    const nlohmann::json d = summary.contains("queries_digest") ? summary["queries_digest"]
                                                                 : s.reader->meta().value("queries_digest", nlohmann::json());
    if (!d.is_string())
      throw FormatError(s.reader->name() +
                        ": no queries_digest (a ranking written before ranking format 1.2): query the shard again "
                        "with vpr-query");
    return d.get<std::string>();
  };
  const std::string digest0 = queries_digest(shards.front());
  for (const Shard& s : shards)
    if (const std::string d = queries_digest(s); d != digest0)
      throw FormatError(s.reader->name() + ": queries_digest \"" + printable(d) + "\" differs from " +
                        shards.front().reader->name() + "'s \"" + printable(digest0) +
                        "\" (the shards must be queried with the same query set)");

  nlohmann::json meta = shards.front().reader->meta();
  meta["queries_digest"] = digest0;
  const ShardInfo& s0 = shards.front().info;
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
  meta["top"] = top;
  meta["merged"] = {{"shards", s0.count},
                    {"images", s0.images},
                    {"digest", s0.digest},
                    {"content", s0.content},
                    {"inputs", names},
                    {"index", indexes},
                    {"build_seconds", builds},
                    {"query_seconds", query_seconds},
                    {"parallel_seconds", parallel}};
  return meta;
}

}  // namespace vpr::eval

// Implements protocol.hpp.
#include <vpr/search/protocol.hpp>

#include <chrono>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/core/utc_time.hpp>

namespace vpr::search {

namespace {

// Reads every `every`-th record, works on `across` at a time, answers in input order. Every record's
// name must be new in the input: a name twice would rank an image twice (formats/descriptor-set.md
// sec. 2).
std::uint64_t run(io::DescriptorReader& reader, unsigned across, std::size_t every,
                  const std::function<void(Answer&)>& work, const AnswerFn& answer) {
  std::size_t position = 0;
  UniqueNames names;
  std::uint64_t queries = 0;
  parallel_ordered_stream<Answer>(
      across,
      [&](Answer& a) {
        while (reader.next(a.query)) {
          names.add(a.query.name, reader.name() + ": record " + std::to_string(position));
          a.position = position++;
          if (a.position % every == 0) return true;
        }
        return false;
      },
      [&](Answer& a) {
        const auto t0 = std::chrono::steady_clock::now();
        work(a);
        a.seconds = seconds_since(t0);
      },
      [&](Answer&& a) {
        ++queries;
        answer(a);
      });
  return queries;
}

}  // namespace

RankOptions rank_options(const Index& index, const Header& queries, std::optional<std::uint32_t> threshold,
                         double ratio, const std::string& score, unsigned threads, std::size_t top) {
  RankOptions opt;
  opt.query.threshold = threshold ? *threshold : threshold_from_ratio(ratio, queries.augmented_bits());
  opt.query.score = index.resolve_score(score);
  opt.query.threads = threads;
  opt.threads = threads;
  opt.top = top;
  return opt;
}

std::uint64_t rank_queries(io::DescriptorReader& queries, const Index& index, const RankOptions& options,
                           const AnswerFn& answer) {
  QueryOptions opt = options.query;
  const unsigned across = std::max(1U, options.threads);
  if (across > 1) opt.threads = 1;
  return run(
      queries, across, 1,
      [&](Answer& a) {
        a.hits = index.query(a.query, opt);
        rank_hits(a.hits, options.top);
      },
      answer);
}

std::uint64_t rank_incremental(io::DescriptorReader& sequence, Index& index, const RankOptions& options,
                               const IncrementalOptions& incremental, const AnswerFn& answer) {
  if (incremental.every == 0) throw UsageError("--every must be at least 1");
  std::vector<std::size_t> positions;  // the sequence position of each indexed image
  std::size_t eligible = 0;            // indexed images at least min_gap positions back
  return run(
      sequence, 1, incremental.every,
      [&](Answer& a) {
        // Earlier images at least min_gap positions back: a prefix of the index that only grows.
        while (eligible < positions.size() && positions[eligible] + incremental.min_gap <= a.position) ++eligible;
        QueryOptions opt = options.query;
        opt.limit = eligible;
        a.hits = index.query(a.query, opt);
        index.add(a.query);
        index.train();
        positions.push_back(a.position);
        rank_hits(a.hits, options.top);
      },
      answer);
}

nlohmann::json ranking_metadata(const Index& index, const Header& queries, const QueryOptions& options,
                                const RankingRun& run) {
  nlohmann::json cues = nlohmann::json::array(), weights = nlohmann::json::array();
  for (const CueLayout& c : queries.cues) {
    cues.push_back(c.spec);
    weights.push_back(c.weight);
  }
  nlohmann::json meta = {{"descriptor", queries.descriptor},
                         {"bits", queries.descriptor_bits},
                         {"augmented_bits", queries.augmented_bits()},
                         {"cues", cues},
                         {"weights", weights},
                         {"method", index.spec()},
                         {"score", options.score},
                         {"threshold", options.threshold},
                         {"protocol", run.incremental ? "incremental" : "index"}};
  if (!queries.cues.empty()) {
    bool same = true;
    for (const CueLayout& c : queries.cues) same = same && c.weight == queries.cues.front().weight;
    if (same) meta["lambda"] = queries.cues.front().weight;
  } else {
    meta["lambda"] = 0;
  }
  if (run.incremental) {
    meta["every"] = run.incremental_options.every;
    meta["min_gap"] = run.incremental_options.min_gap;
  } else {
    meta["index"] = run.index;
    if (run.index_info.contains("build_seconds")) meta["build_seconds"] = run.index_info["build_seconds"];
  }
  if (!run.label.empty()) meta["label"] = run.label;
  if (!run.shard.is_null()) meta["shard"] = run.shard;
  nlohmann::json history = to_json(queries)["history"];
  for (const auto& e : run.entries) history.push_back(to_json(e));
  meta["history"] = history;
  return meta;
}

}  // namespace vpr::search

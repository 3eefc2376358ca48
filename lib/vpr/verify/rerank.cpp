#include "vpr/verify/rerank.hpp"

#include <algorithm>
#include <chrono>
#include <memory>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/search/index.hpp>

namespace vpr::verify {

namespace {

// Reads the rest of `reader`'s set, each record packed by `matcher`.
Images load(io::DescriptorReader& reader, const Matcher& matcher) {
  Images im;
  im.name = reader.name();
  UniqueNames names;
  ImageRecord record;
  for (std::size_t k = 0; reader.next(record); ++k) {
    names.add(record.name, im.name + ": record " + std::to_string(k));
    im.by_name.emplace(record.name, k);
    im.rows.push_back(matcher.pack(record));
    record.descriptors = BitMatrix();
    record.cue_bits = BitMatrix();
    record.cue_values = {};
    im.records.push_back(std::move(record));
    record = ImageRecord();
  }
  return im;
}

// One query of the ranking on its way through the workers.
struct Work {
  eval::QueryResult input;
  std::size_t query = 0;                // in Q
  std::vector<std::size_t> references;  // in DB, for the first `top` items
  eval::QueryResult output;
};

}  // namespace

std::size_t Images::find(const std::string& image, const std::string& ranking, const char* role) const {
  const auto it = by_name.find(image);
  if (it == by_name.end())
    throw FormatError(ranking + ": " + role + " image '" + printable(image) + "' is not in " + name);
  return it->second;
}

Sets load_sets(io::DescriptorReader& queries, io::DescriptorReader* database, bool with_cues) {
  const Header& layout = queries.header();
  if (database != nullptr && !layout.same_layout(database->header()))
    throw FormatError(queries.name() + ": descriptor layout " + layout.layout_string() +
                      " differs from the database's " + database->header().layout_string() + " (" + database->name() +
                      ")");
  Sets sets{Matcher(layout, with_cues), Images(), std::nullopt};
  sets.queries = load(queries, sets.matcher);
  if (database != nullptr) sets.other = load(*database, sets.matcher);
  return sets;
}

Sets load_sets(const std::string& queries, const std::string& database, bool with_cues) {
  const auto q = io::open_reader(queries);
  const auto db = database != queries ? io::open_reader(database) : nullptr;
  return load_sets(*q, db.get(), with_cues);
}

RerankOptions rerank_options(const Request& request) {
  RerankOptions o;
  o.pair.model.model = parse_model(request.model, "--model");
  o.pair.model.estimator = parse_estimator(request.estimator, "--estimator");
  o.pair.model.inlier_px = request.inlier_px;
  o.pair.model.confidence = request.confidence;
  o.pair.model.max_iterations = request.max_iterations;
  if (!request.camera.empty()) o.pair.model.camera = parse_camera(request.camera, "--camera");
  check(o.pair.model);
  if (!(request.ratio >= 0 && request.ratio <= 1)) throw UsageError("--ratio must be in [0, 1]");
  o.pair.score = parse_score(request.score, "--score");
  o.pair.seed = request.seed;
  o.pair.match.with_cues = request.with_cues;
  o.pair.match.ratio = request.ratio;
  o.top = request.top;
  o.min_inliers = request.min_inliers;
  o.threads = request.threads;
  return o;
}

std::uint32_t match_threshold(const Request& request, const Matcher& matcher) {
  return request.threshold ? *request.threshold
                           : search::threshold_from_ratio(request.threshold_ratio, matcher.distance_bits());
}

nlohmann::json rerank_params(const RerankOptions& options, const Sets& sets) {
  nlohmann::json params = options.pair.to_json();
  params["top"] = options.top;
  params["min_inliers"] = options.min_inliers;
  params["queries"] = sets.queries.name;
  params["database"] = sets.database().name;
  return params;
}

nlohmann::json rerank_meta(nlohmann::json input, const nlohmann::json& params, const std::string& label,
                           const std::optional<ProvenanceEntry>& entry) {
  input["verify"] = params;
  if (!label.empty()) input["label"] = label;
  if (entry) {
    if (!input.contains("history") || !input["history"].is_array()) input["history"] = nlohmann::json::array();
    input["history"].push_back(to_json(*entry));
  }
  return input;
}

RerankStats rerank(eval::RankingReader& ranking, const Sets& sets, const RerankOptions& options,
                   const std::function<void(const eval::QueryResult&)>& write,
                   const std::function<void(const RerankStats&)>& progress) {
  const Images& q = sets.queries;
  const Images& db = sets.database();
  RerankStats stats;
  parallel_ordered_stream<Work>(
      options.threads,
      [&](Work& w) {
        if (!ranking.next(w.input)) return false;
        w.query = q.find(w.input.query, ranking.name(), "query");
        const std::size_t n = options.top == 0 ? w.input.items.size() : std::min(options.top, w.input.items.size());
        for (std::size_t k = 0; k < n; ++k)
          w.references.push_back(db.find(w.input.items[k].reference, ranking.name(), "reference"));
        return true;
      },
      [&](Work& w) {
        const auto t0 = std::chrono::steady_clock::now();
        Matcher::Scratch s;
        const ImageRecord& qr = q.records[w.query];
        std::vector<eval::RankedItem> scored;
        for (std::size_t k = 0; k < w.references.size(); ++k) {
          const std::size_t ref = w.references[k];
          const PairResult r =
              verify_pair(sets.matcher, qr, q.rows[w.query], db.records[ref], db.rows[ref], options.pair, s);
          if (r.estimate.inliers < options.min_inliers) continue;
          scored.push_back({w.input.items[k].rank, w.input.items[k].reference, r.score, r.estimate.inliers});
        }
        // Best verified score first; ties keep the input's order. Ranks are renumbered from 0.
        std::stable_sort(scored.begin(), scored.end(),
                         [](const eval::RankedItem& a, const eval::RankedItem& b) { return a.score > b.score; });
        for (std::size_t r = 0; r < scored.size(); ++r) scored[r].rank = r;
        w.output = {w.input.query, std::move(scored), 0};
        w.output.seconds = w.input.seconds + seconds_since(t0);
      },
      [&](Work&& w) {
        write(w.output);
        stats.pairs += w.references.size();
        stats.kept += w.output.items.size();
        ++stats.queries;
        if (progress) progress(stats);
      });
  return stats;
}

}  // namespace vpr::verify

// The paper's metrics (formats/metrics.md): AP and mAP, recall@N, precision@N, the global PR curve.
#pragma once

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/eval/ground_truth.hpp>
#include <vpr/eval/plot.hpp>
#include <vpr/eval/ranking.hpp>

namespace vpr::eval {

// Per-query relevance of a ranked list: +1 positive, 0 negative, -1 junk.
std::vector<int> relevance_of(const GroundTruth& gt, const QueryResult& q);

// Philbin's compute_ap: junk skipped without advancing the rank, trapezoids from (R=0, P=1).
double ap_oxford(const std::vector<int>& rel, std::size_t positives);
// Non-interpolated AP (mean precision at each positive's rank), stopping at recall 1.
double ap_step(const std::vector<int>& rel, std::size_t positives);

struct PrPoint {
  double fraction = 0;    // of all pairs taken (schedule) or 0 for the score curve
  std::size_t taken = 0;  // pairs taken
  double score = 0;       // lowest score taken
  double precision = 1, recall = 0;
};

struct PairLabel {
  double score;
  bool positive;
};

// The paper's schedule: the top 1.2^k / 10^4 of the pairs (by score, ties in input order), k = 0, 1,
// ..., starting at (P=1, R=0), stopping at recall 1 or at all pairs.
std::vector<PrPoint> pr_schedule(const std::vector<PairLabel>& pairs, std::size_t positives);
// One point per distinct score (all pairs with score >= s), starting at (P=1, R=0).
std::vector<PrPoint> pr_by_score(const std::vector<PairLabel>& pairs, std::size_t positives);
double max_f1(const std::vector<PrPoint>& curve);
double pr_auc(const std::vector<PrPoint>& curve);  // trapezoids over recall
double recall_at_full_precision(const std::vector<PrPoint>& curve);

struct EvalOptions {
  std::vector<std::size_t> at = {1, 5, 10};
  std::string ap_rule = "oxford";  // oxford|step: which one is `map`
};

struct Evaluation {
  nlohmann::json metrics;  // formats/metrics.md sec. 3, one ranking
  std::vector<PrPoint> schedule, by_score;
  std::size_t unknown_queries = 0, unknown_references = 0;
};

Evaluation evaluate(const GroundTruth& gt, const Ranking& ranking, const EvalOptions& options);
// The curve TSV of --pr-out (formats/metrics.md sec. 4).
std::string pr_tsv(const std::vector<std::pair<std::string, const Evaluation*>>& evals);
// A human-readable table of the main numbers, one row per ranking.
std::string metrics_table(const std::vector<std::pair<std::string, const Evaluation*>>& evals);

// The name of a ranking in legends, tables and every line of the PR-curve TSV: its metadata `label`,
// else the file's stem, as printable() shows it (no tab or line break to break the TSV) and cut to
// kMaxLabelBytes: a label as long as the ranking's 1 MiB metadata line, repeated on each of the
// curve's points, made the TSV grow with labels times points.
inline constexpr std::size_t kMaxLabelBytes = 200;
std::string ranking_label(const Ranking& ranking);

// The metrics document (formats/metrics.md sec. 1): the ground truth (`gt_path` as given), the
// settings, `provenance` (the run's entry) and one RANKING object per evaluation (sec. 3), labelled,
// in the order given.
nlohmann::json metrics_document(const GroundTruth& gt, const std::string& gt_path, const EvalOptions& options,
                                const nlohmann::json& provenance,
                                const std::vector<std::pair<std::string, const Evaluation*>>& evals);

// The document as vpr-evaluate writes it: indented as dump(2) down to the RANKING objects' values,
// each value below (a provenance's history, cues, ...: copied from the ranking's metadata) compact on
// its line, so that the text stays within a few times the size of what it copies.
std::string metrics_text(const nlohmann::json& doc);

// The score PR curve of each evaluation as a figure series (recall, precision), labelled.
std::vector<Series> pr_series(const std::vector<std::pair<std::string, const Evaluation*>>& evals);

// A parameter sweep (--plot-sweep PARAM[:METRIC]): METRIC (default map) against the ranking
// provenance's number PARAM.
struct Sweep {
  std::string param, metric = "map";
};
Sweep parse_sweep(const std::string& text);
// One series per descriptor (provenance `descriptor`; "rankings" without one), in order of the
// descriptor's JSON text, its points sorted by PARAM. `names[i]` names evals[i] in messages: a
// UsageError for a ranking whose provenance has no number PARAM or a METRIC that is not a number.
std::vector<Series> sweep_series(const std::vector<const Evaluation*>& evals, const std::vector<std::string>& names,
                                 const Sweep& sweep);

}  // namespace vpr::eval

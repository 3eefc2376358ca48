// Metrics of formats/metrics.md; the protocols of the paper (Schlegel & Grisetti 2019, sec. IV-C).
#include <vpr/eval/metrics.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <numeric>
#include <set>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>

namespace vpr::eval {

std::vector<int> relevance_of(const GroundTruth& gt, const QueryResult& q) {
  std::vector<int> rel;
  rel.reserve(q.items.size());
  for (const auto& it : q.items) {
    const Relevance* r = gt.label(q.query, it.reference);
    rel.push_back(r == nullptr ? 0 : *r == Relevance::kJunk ? -1 : 1);
  }
  return rel;
}

double ap_oxford(const std::vector<int>& rel, std::size_t positives) {
  if (positives == 0) return 0;
  double old_recall = 0, old_precision = 1, ap = 0;
  std::size_t hits = 0, j = 0;
  for (int r : rel) {
    if (r < 0) continue;  // junk: skipped, the rank does not advance
    if (r > 0) ++hits;
    const double recall = static_cast<double>(hits) / static_cast<double>(positives);
    const double precision = static_cast<double>(hits) / static_cast<double>(j + 1);
    ap += (recall - old_recall) * ((old_precision + precision) / 2.0);
    old_recall = recall;
    old_precision = precision;
    ++j;
  }
  return ap;
}

double ap_step(const std::vector<int>& rel, std::size_t positives) {
  if (positives == 0) return 0;
  double sum = 0;
  std::size_t hits = 0, j = 0;
  for (int r : rel) {
    if (r < 0) continue;
    ++j;
    if (r > 0) {
      ++hits;
      sum += static_cast<double>(hits) / static_cast<double>(j);
      if (hits == positives) break;
    }
  }
  return sum / static_cast<double>(positives);
}

namespace {

std::vector<PairLabel> sorted_pairs(std::vector<PairLabel> pairs) {
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const PairLabel& a, const PairLabel& b) { return a.score > b.score; });
  return pairs;
}

PrPoint point(std::size_t taken, std::size_t tp, std::size_t positives, double score, double fraction) {
  PrPoint p;
  p.fraction = fraction;
  p.taken = taken;
  p.score = score;
  p.precision = taken == 0 ? 1.0 : static_cast<double>(tp) / static_cast<double>(taken);
  p.recall = positives == 0 ? 0.0 : static_cast<double>(tp) / static_cast<double>(positives);
  return p;
}

}  // namespace

std::vector<PrPoint> pr_schedule(const std::vector<PairLabel>& input, std::size_t positives) {
  const auto pairs = sorted_pairs(input);
  std::vector<std::size_t> tp(pairs.size() + 1, 0);
  for (std::size_t i = 0; i < pairs.size(); ++i) tp[i + 1] = tp[i] + (pairs[i].positive ? 1 : 0);
  std::vector<PrPoint> out = {point(0, 0, positives, pairs.empty() ? 0 : pairs.front().score, 0)};
  if (pairs.empty()) return out;
  const double n = static_cast<double>(pairs.size());
  for (int k = 0;; ++k) {
    const double fraction = std::min(1.0, std::pow(1.2, k) / 1e4);
    const auto taken =
        std::clamp<std::size_t>(static_cast<std::size_t>(std::ceil(fraction * n - 1e-9)), 1, pairs.size());
    if (taken != out.back().taken) out.push_back(point(taken, tp[taken], positives, pairs[taken - 1].score, fraction));
    if (fraction >= 1.0 || (positives > 0 && tp[taken] == positives)) break;
  }
  return out;
}

std::vector<PrPoint> pr_by_score(const std::vector<PairLabel>& input, std::size_t positives) {
  const auto pairs = sorted_pairs(input);
  std::vector<PrPoint> out = {point(0, 0, positives, pairs.empty() ? 0 : pairs.front().score, 0)};
  std::size_t tp = 0;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    if (pairs[i].positive) ++tp;
    if (i + 1 == pairs.size() || pairs[i + 1].score != pairs[i].score)
      out.push_back(
          point(i + 1, tp, positives, pairs[i].score, static_cast<double>(i + 1) / static_cast<double>(pairs.size())));
  }
  return out;
}

double max_f1(const std::vector<PrPoint>& curve) {
  double best = 0;
  for (const auto& p : curve)
    if (p.precision + p.recall > 0) best = std::max(best, 2 * p.precision * p.recall / (p.precision + p.recall));
  return best;
}

double pr_auc(const std::vector<PrPoint>& curve) {
  double area = 0;
  for (std::size_t i = 1; i < curve.size(); ++i)
    area += (curve[i].recall - curve[i - 1].recall) * (curve[i].precision + curve[i - 1].precision) / 2;
  return area;
}

double recall_at_full_precision(const std::vector<PrPoint>& curve) {
  double best = 0;
  for (const auto& p : curve)
    if (p.taken > 0 && p.precision >= 1.0) best = std::max(best, p.recall);
  return best;
}

Evaluation evaluate(const GroundTruth& gt, const Ranking& rk, const EvalOptions& opt) {
  if (opt.ap_rule != "oxford" && opt.ap_rule != "step")
    throw UsageError("AP rule '" + opt.ap_rule + "' is not oxford or step");
  Evaluation ev;
  nlohmann::json per_query = nlohmann::json::object(), per_query_step = nlohmann::json::object();
  nlohmann::json no_positive = nlohmann::json::array(), not_ranked = nlohmann::json::array();
  nlohmann::json unknown_names = nlohmann::json::array(), unknown_ref_names = nlohmann::json::array();
  std::set<std::string> ranked, unknown_refs;
  std::vector<PairLabel> pairs;
  std::vector<double> hits_at(opt.at.size(), 0), prec_at(opt.at.size(), 0);
  double sum_oxford = 0, sum_step = 0, seconds = 0;
  std::size_t evaluated = 0;
  for (const auto& q : rk.queries) {
    seconds += q.seconds;
    if (!gt.has_query(q.query)) {
      ++ev.unknown_queries;
      if (unknown_names.size() < 10) unknown_names.push_back(q.query);
      continue;
    }
    ranked.insert(q.query);
    for (const auto& it : q.items)
      if (!gt.names(it.reference) && unknown_refs.insert(it.reference).second && unknown_ref_names.size() < 10)
        unknown_ref_names.push_back(it.reference);
    const auto rel = relevance_of(gt, q);
    for (std::size_t i = 0; i < rel.size(); ++i)
      if (rel[i] >= 0) pairs.push_back({q.items[i].score, rel[i] > 0});
    const std::size_t npos = gt.positives(q.query);
    if (npos == 0) {
      no_positive.push_back(q.query);
      per_query[q.query] = nullptr;
      per_query_step[q.query] = nullptr;
      continue;
    }
    ++evaluated;
    const double a = ap_oxford(rel, npos), s = ap_step(rel, npos);
    sum_oxford += a;
    sum_step += s;
    per_query[q.query] = opt.ap_rule == "oxford" ? a : s;
    per_query_step[q.query] = s;
    for (std::size_t k = 0; k < opt.at.size(); ++k) {
      std::size_t seen = 0, hits = 0;
      for (int r : rel) {
        if (r < 0) continue;
        if (seen++ >= opt.at[k]) break;
        if (r > 0) ++hits;
      }
      if (hits > 0) hits_at[k] += 1;
      prec_at[k] += static_cast<double>(hits) / static_cast<double>(opt.at[k]);
    }
  }
  for (const auto& q : gt.queries()) {
    if (ranked.count(q)) continue;
    not_ranked.push_back(q);
    if (gt.positives(q) == 0) {
      no_positive.push_back(q);
      per_query[q] = nullptr;
      per_query_step[q] = nullptr;
    } else {
      ++evaluated;  // never ranked: AP 0, no hit at any N
      per_query[q] = 0.0;
      per_query_step[q] = 0.0;
    }
  }
  ev.unknown_references = unknown_refs.size();
  const auto positives = gt.total_positives();
  ev.schedule = pr_schedule(pairs, positives);
  ev.by_score = pr_by_score(pairs, positives);
  const double ne = static_cast<double>(evaluated);
  auto mean = [&](double s) -> nlohmann::json {
    return evaluated == 0 ? nlohmann::json(nullptr) : nlohmann::json(s / ne);
  };
  nlohmann::json recall_at = nlohmann::json::object(), precision_at = nlohmann::json::object();
  for (std::size_t k = 0; k < opt.at.size(); ++k) {
    recall_at[std::to_string(opt.at[k])] = mean(hits_at[k]);
    precision_at[std::to_string(opt.at[k])] = mean(prec_at[k]);
  }
  auto& m = ev.metrics;
  m["ranking"] = rk.path;
  m["provenance"] = rk.meta;
  m["ap_rule"] = opt.ap_rule;
  m["map"] = mean(opt.ap_rule == "oxford" ? sum_oxford : sum_step);
  m["map_oxford"] = mean(sum_oxford);
  m["map_step"] = mean(sum_step);
  m["recall_at"] = recall_at;
  m["precision_at"] = precision_at;
  m["max_f1"] = max_f1(ev.by_score);
  m["max_f1_schedule"] = max_f1(ev.schedule);
  m["pr_auc"] = pr_auc(ev.by_score);
  m["recall_at_100_precision"] = recall_at_full_precision(ev.by_score);
  m["mean_seconds_per_image"] =
      rk.queries.empty() || !rk.timed
          ? nlohmann::json(nullptr)
          : nlohmann::json((seconds + rk.meta.value("build_seconds", 0.0)) / static_cast<double>(rk.queries.size()));
  m["pairs"] = {{"lines", rk.lines}, {"evaluated", pairs.size()}, {"positives", positives}};
  m["queries"] = {{"ground_truth", gt.queries().size()},
                  {"ranked", rk.queries.size()},
                  {"evaluated", evaluated},
                  {"no_positive", no_positive},
                  {"not_ranked", not_ranked},
                  {"unknown", ev.unknown_queries},
                  {"unknown_names", unknown_names},
                  {"unknown_references", ev.unknown_references},
                  {"unknown_reference_names", unknown_ref_names}};
  m["per_query"] = per_query;
  m["per_query_step"] = per_query_step;
  return ev;
}

std::string pr_tsv(const std::vector<std::pair<std::string, const Evaluation*>>& evals) {
  std::string out = "# ranking\tcurve\tfraction\tpairs\tscore\tprecision\trecall\n";
  char buf[512];
  for (const auto& [name, ev] : evals) {
    for (const auto* curve : {&ev->schedule, &ev->by_score}) {
      const char* kind = curve == &ev->schedule ? "schedule" : "score";
      for (const auto& p : *curve) {
        std::snprintf(buf, sizeof buf, "\t%s\t%.6g\t%zu\t%.9g\t%.6f\t%.6f\n", kind, p.fraction, p.taken, p.score,
                      p.precision, p.recall);
        out += name + buf;
      }
    }
  }
  return out;
}

std::string metrics_table(const std::vector<std::pair<std::string, const Evaluation*>>& evals) {
  std::string out;
  char buf[512];
  std::snprintf(buf, sizeof buf, "%-28s %7s %7s %7s %7s %7s %7s %9s\n", "ranking", "mAP", "R@1", "P@1", "maxF1", "AUC",
                "R@P=1", "s/image");
  out += buf;
  // A metric the run has none of (null: no seconds column, no queries) shows as "-".
  const auto cell = [](const nlohmann::json& j, int width, bool general) {
    char text[64];
    if (!j.is_number())
      std::snprintf(text, sizeof text, "%*s", width, "-");
    else if (general)
      std::snprintf(text, sizeof text, "%*.4g", width, j.get<double>());
    else
      std::snprintf(text, sizeof text, "%*.4f", width, j.get<double>());
    return std::string(text);
  };
  for (const auto& [name, ev] : evals) {
    const auto& m = ev->metrics;
    const auto first = [&](const char* key) { return m[key].empty() ? nlohmann::json() : m[key].begin().value(); };
    std::snprintf(buf, sizeof buf, "%-28s", name.c_str());
    out += buf;
    for (const nlohmann::json& v : {m["map"], first("recall_at"), first("precision_at"), m["max_f1"], m["pr_auc"],
                                    m["recall_at_100_precision"]})
      out += cell(v, 8, false);
    out += cell(m["mean_seconds_per_image"], 10, true);
    out += '\n';
  }
  return out;
}

std::string ranking_label(const Ranking& ranking) {
  const std::string label = ranking.meta.contains("label") && ranking.meta["label"].is_string()
                                ? ranking.meta["label"].get<std::string>()
                                : std::filesystem::path(ranking.path).stem().string();
  return printable(label, kMaxLabelBytes);
}

nlohmann::json metrics_document(const GroundTruth& gt, const std::string& gt_path, const EvalOptions& options,
                                const nlohmann::json& provenance,
                                const std::vector<std::pair<std::string, const Evaluation*>>& evals) {
  nlohmann::json doc = {
      {"format", "vpr-metrics"},
      {"version", "1.1"},
      {"ground_truth", {{"path", gt_path}, {"queries", gt.queries().size()}, {"positives", gt.total_positives()}}},
      {"settings", {{"at", options.at}, {"ap_rule", options.ap_rule}}},
      {"provenance", provenance},
      {"rankings", nlohmann::json::array()}};
  for (const auto& [label, e] : evals) {
    nlohmann::json m = e->metrics;
    m["label"] = label;
    doc["rankings"].push_back(std::move(m));
  }
  return doc;
}

std::string metrics_text(const nlohmann::json& doc) { return json_fields::dump_indented(doc, 4) + "\n"; }

std::vector<Series> pr_series(const std::vector<std::pair<std::string, const Evaluation*>>& evals) {
  std::vector<Series> series;
  for (const auto& [label, e] : evals) {
    Series s{label, {}};
    for (const auto& p : e->by_score) s.points.emplace_back(p.recall, p.precision);
    series.push_back(std::move(s));
  }
  return series;
}

Sweep parse_sweep(const std::string& text) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) return {text, "map"};
  return {text.substr(0, colon), text.substr(colon + 1)};
}

std::vector<Series> sweep_series(const std::vector<const Evaluation*>& evals, const std::vector<std::string>& names,
                                 const Sweep& sweep) {
  std::map<std::string, Series> by_descriptor;
  for (std::size_t i = 0; i < evals.size(); ++i) {
    const auto& m = evals[i]->metrics;
    const auto& prov = m["provenance"];
    if (!prov.contains(sweep.param) || !prov[sweep.param].is_number())
      throw UsageError(names[i] + ": the ranking's provenance has no number '" + sweep.param + "' for --plot-sweep");
    if (!m.contains(sweep.metric) || !m[sweep.metric].is_number())
      throw UsageError("--plot-sweep: '" + sweep.metric + "' is not a numeric metric");
    const std::string d = prov.contains("descriptor") ? prov["descriptor"].dump() : std::string("\"ranking\"");
    auto& s = by_descriptor[d];
    s.label = prov.contains("descriptor") && prov["descriptor"].is_string() ? prov["descriptor"].get<std::string>()
                                                                            : "rankings";
    s.points.emplace_back(prov[sweep.param].get<double>(), m[sweep.metric].get<double>());
  }
  std::vector<Series> series;
  for (auto& [d, s] : by_descriptor) {
    std::sort(s.points.begin(), s.points.end());
    series.push_back(std::move(s));
  }
  return series;
}

}  // namespace vpr::eval

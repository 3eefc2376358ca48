// vpr-evaluate: the paper's metrics of rankings against ground truth (docs/vpr-evaluate.md).
#include "evaluate.hpp"

#include <algorithm>
#include <filesystem>
#include <iostream>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>
#include <vpr/eval/metrics.hpp>
#include <vpr/eval/plot.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::tools {

namespace {

// The format a plot file asks for by its extension; a usage error for anything but .svg or .png.
eval::PlotFormat plot_format_of(const std::string& option, const std::string& path) {
  const auto f = eval::plot_format(path);
  if (!f)
    throw UsageError(option + ": '" + path + "' must end in .svg or .png (the format is chosen by the extension)");
  return *f;
}

}  // namespace

int RunEvaluate(int argc, char** argv) {
  cli::Tool tool("vpr-evaluate",
                 "Score rankings (formats/ranking.md) against ground truth (formats/ground-truth.md): mAP,\n"
                 "recall@N, precision@N, the global PR curve, max F1, AUC-PR; JSON per formats/metrics.md.");
  std::string gt_path, format = "json", pr_out, plot, sweep, title;
  std::vector<std::string> rankings;
  eval::EvalOptions opt;
  auto& app = tool.app();
  app.add_option("rankings", rankings, "ranking TSV files written by vpr-query ('-' = stdin)")->required();
  app.add_option("-g,--ground-truth", gt_path, "the ground-truth TSV (vpr-groundtruth; '-' = stdin)")->required();
  app.add_option("-n,--at", opt.at, "the N of recall@N and precision@N (repeatable)")->capture_default_str();
  app.add_option("--ap-rule", opt.ap_rule, "which AP is 'map': oxford (trapezoids) or step (mean precision at hits)")
      ->check(CLI::IsMember({"oxford", "step"}))
      ->capture_default_str();
  app.add_option("-o,--output", tool.common().output, "metrics output ('-' = stdout)")->capture_default_str();
  app.add_option("--format", format, "output: json or table")
      ->check(CLI::IsMember({"json", "table"}))
      ->capture_default_str();
  app.add_option("--pr-out", pr_out, "write the PR curves as TSV");
  app.add_option("--plot", plot, "write the PR curves of all rankings as one figure: FILE.svg or FILE.png");
  app.add_option("--plot-sweep", sweep,
                 "PARAM[:METRIC]: plot METRIC (default map) against provenance PARAM, one line per descriptor; file "
                 "name from --plot-sweep-out");
  std::string sweep_out;
  app.add_option("--plot-sweep-out", sweep_out, "the figure of --plot-sweep: FILE.svg or FILE.png");
  app.add_option("--title", title, "figure title (default: the ground truth's name)");

  return tool.run(argc, argv, [&] {
    for (auto n : opt.at)
      if (n == 0) throw UsageError("--at: N must be at least 1");
    if (!sweep.empty() && sweep_out.empty()) throw UsageError("--plot-sweep needs --plot-sweep-out FILE.svg|FILE.png");
    if (sweep.empty() && !sweep_out.empty()) throw UsageError("--plot-sweep-out needs --plot-sweep PARAM[:METRIC]");
    const auto plot_format = plot.empty() ? eval::PlotFormat::kSvg : plot_format_of("--plot", plot);
    const auto sweep_format =
        sweep_out.empty() ? eval::PlotFormat::kSvg : plot_format_of("--plot-sweep-out", sweep_out);
    const auto from_stdin = static_cast<std::size_t>(std::count(rankings.begin(), rankings.end(), "-"));
    if (from_stdin > 1) throw UsageError("stdin ('-') can be read once: give at most one ranking as '-'");
    if (from_stdin == 1 && io::is_std_stream(gt_path))
      throw UsageError("the ground truth and a ranking cannot both come from stdin ('-')");
    const auto gt = eval::read_ground_truth_tsv(gt_path);
    std::vector<eval::Evaluation> evals;
    std::vector<std::string> labels;
    for (const auto& path_arg : rankings) {
      const auto rk = eval::read_ranking(path_arg);
      const std::string path = io::display_name(path_arg, false);
      evals.push_back(eval::evaluate(gt, rk, opt));
      labels.push_back(eval::ranking_label(rk));
      const auto& e = evals.back();
      if (e.unknown_queries > 0)
        tool.warn(path + ": " + std::to_string(e.unknown_queries) +
                  " queries are not in the ground truth (skipped), e.g. '" +
                  e.metrics["queries"]["unknown_names"][0].get<std::string>() + "'");
      if (e.unknown_references > 0)
        tool.warn(path + ": " + std::to_string(e.unknown_references) +
                  " references are named nowhere in the ground truth (counted as negatives), e.g. '" +
                  e.metrics["queries"]["unknown_reference_names"][0].get<std::string>() + "'");
      const auto np = e.metrics["queries"]["no_positive"].size();
      if (np > 0)
        tool.info(path + ": " + std::to_string(np) + " queries have no positive (AP undefined, left out of mAP)");
    }
    std::vector<std::pair<std::string, const eval::Evaluation*>> named;
    for (std::size_t i = 0; i < evals.size(); ++i) named.emplace_back(labels[i], &evals[i]);
    if (title.empty()) title = io::is_std_stream(gt_path) ? "stdin" : std::filesystem::path(gt_path).stem().string();
    const std::string table = eval::metrics_table(named);
    // Every output or none: a plot that cannot be written leaves no metrics behind either.
    io::OutputSet outputs;
    if (format == "json") {
      const auto doc = eval::metrics_document(gt, gt_path, opt, to_json(tool.provenance(), Details::kIfAny), named);
      outputs.write(tool.common().output, eval::metrics_text(doc));
    } else {
      outputs.write(tool.common().output, table);
    }
    if (!pr_out.empty()) outputs.write(pr_out, eval::pr_tsv(named));
    if (!plot.empty())
      outputs.write(plot, eval::render(eval::line_chart(eval::pr_series(named), "Precision-recall: " + title, "recall",
                                                        "precision", true),
                                       plot_format));
    if (!sweep.empty()) {
      const eval::Sweep sw = eval::parse_sweep(sweep);
      std::vector<const eval::Evaluation*> all;
      std::vector<std::string> names;
      for (std::size_t i = 0; i < evals.size(); ++i) {
        all.push_back(&evals[i]);
        names.push_back(io::display_name(rankings[i], false));
      }
      outputs.write(sweep_out, eval::render(eval::line_chart(eval::sweep_series(all, names, sw),
                                                             sw.metric + " vs " + sw.param + ": " + title, sw.param,
                                                             sw.metric, false),
                                            sweep_format));
    }
    outputs.commit();
    if (format == "json" && !tool.common().quiet) std::cerr << table;
  });
}

}  // namespace vpr::tools

// vpr-verify: re-score the top candidates of a ranking by geometric verification
// (docs/vpr-verify.md, formats/ranking.md).
#include "verify.hpp"

#include <chrono>
#include <cstdio>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/verify/rerank.hpp>

namespace vpr::tools {

int RunVerify(int argc, char** argv) {
  cli::Tool tool("vpr-verify",
                 "Re-score the top K references of every query of a ranking by geometric verification: mutual\n"
                 "nearest-neighbour descriptor matches, a robust geometric model (OpenCV USAC or RANSAC), score =\n"
                 "inliers; writes a ranking (formats/ranking.md) one query at a time.");
  std::string ranking = "-", queries, database, label;
  verify::Request r;
  std::uint32_t threshold_value = 0;
  auto& app = tool.app();
  app.add_option("ranking", ranking, "ranking TSV to verify ('-' = stdin)")->capture_default_str();
  app.add_option("--queries", queries, "descriptor set holding the ranking's query images")->required();
  app.add_option("--database", database, "descriptor set holding the ranking's reference images")->required();
  app.add_option("-k,--top", r.top, "verify the K best references of each query (0 = all); the rest are dropped")
      ->capture_default_str();
  app.add_option("--model", r.model, "geometric model: homography, fundamental, essential (needs --camera), affine")
      ->capture_default_str();
  app.add_option("--estimator", r.estimator, "robust estimator: usac (OpenCV's USAC framework) or ransac")
      ->capture_default_str();
  CLI::Option* threshold = app.add_option(
      "--threshold", threshold_value, "descriptors match when their distance is <= T (overrides --threshold-ratio)");
  app.add_option("--threshold-ratio", r.threshold_ratio,
                 "match threshold as a fraction R of the compared length D (base bits, or the augmented length with "
                 "--with-cues): distance < floor(R * D), as in vpr-query")
      ->capture_default_str();
  app.add_option("--ratio", r.ratio,
                 "ratio test: keep a match only if its distance < R x the query descriptor's second nearest (0 = off; "
                 "DLoopDetector uses 0.6)")
      ->capture_default_str();
  app.add_flag("--with-cues", r.with_cues, "match on the augmented distance (cue bits included), not the base bits");
  app.add_option("--inlier-px", r.inlier_px, "maximum reprojection or epipolar error of an inlier, pixels")
      ->capture_default_str();
  app.add_option("--confidence", r.confidence, "the estimator's confidence")->capture_default_str();
  app.add_option("--max-iterations", r.max_iterations, "the estimator's iteration limit")->capture_default_str();
  app.add_option("--camera", r.camera, "with --model essential: the pinhole camera of both sets, fx,fy,cx,cy (pixels)");
  app.add_option("--score", r.score, "verified score: inliers, or fraction (inliers / query descriptors)")
      ->capture_default_str();
  app.add_option(
         "--min-inliers", r.min_inliers,
         "drop references with fewer inliers (the acceptance rule of a loop-closure detector: DLoopDetector 12, "
         "ORB-SLAM and RTAB-Map about 20)")
      ->capture_default_str();
  app.add_option("--label", label, "name of this run in legends and tables (metadata key 'label')");
  app.add_option("-o,--output", tool.common().output, "verified ranking TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    const int stdin_uses = (ranking == "-") + (queries == "-") + (database == "-");
    if (stdin_uses > 1) throw UsageError("only one of the ranking, --queries and --database can come from stdin");
    if (threshold->count() > 0) r.threshold = threshold_value;
    r.seed = tool.common().seed;
    r.threads = tool.threads();
    verify::RerankOptions ro = verify::rerank_options(r);
    const verify::Sets sets = verify::load_sets(queries, database, r.with_cues);
    ro.pair.match.threshold = verify::match_threshold(r, sets.matcher);

    eval::RankingReader reader(ranking);
    const nlohmann::json params = verify::rerank_params(ro, sets);
    std::optional<ProvenanceEntry> entry;
    if (!tool.common().no_history) entry = tool.provenance(params);
    io::ByteSink out(tool.common().output);
    out.write(eval::ranking_preamble(verify::rerank_meta(reader.meta(), params, label, entry)));
    out.flush();

    auto bar = tool.progress("vpr-verify", "queries");
    const auto start = std::chrono::steady_clock::now();
    const verify::RerankStats stats = verify::rerank(
        reader, sets, ro,
        [&](const eval::QueryResult& q) {
          out.write(eval::ranking_lines(q));
          out.flush();
        },
        [&](const verify::RerankStats& s) { bar.update(s.queries, std::nullopt); });
    // The input's summary (a shard's queries_digest) stays with the queries it describes.
    if (!reader.summary().empty()) out.write(eval::ranking_summary(reader.summary()));
    out.commit();
    bar.finish();
    const double seconds = seconds_since(start);
    char line[240];
    std::snprintf(line, sizeof line,
                  "%llu queries, %llu pairs verified, %llu kept in %.2f s (%.2f ms per pair); %s, threshold %u",
                  static_cast<unsigned long long>(stats.queries), static_cast<unsigned long long>(stats.pairs),
                  static_cast<unsigned long long>(stats.kept), seconds,
                  stats.pairs > 0 ? 1e3 * seconds / static_cast<double>(stats.pairs) : 0.0, r.model.c_str(),
                  ro.pair.match.threshold);
    tool.info(line);
  });
}

}  // namespace vpr::tools

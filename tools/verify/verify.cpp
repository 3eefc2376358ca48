// vpr-verify: re-score the top candidates of a ranking by geometric verification
// (docs/vpr-verify.md, formats/ranking.md).
#include "verify.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <memory>
#include <unordered_map>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index.hpp>
#include <vpr/verify/verify.hpp>

namespace vpr::tools {

namespace {

struct VerifyCli {
  std::string ranking = "-";
  std::string queries, database;
  std::size_t top = 10;
  std::string model = "fundamental";
  std::string estimator = "usac";
  std::uint32_t threshold = 0;
  double threshold_ratio = 0.1;
  double ratio = 0;
  bool with_cues = false;
  double inlier_px = 2.0;
  double confidence = 0.99;
  int max_iterations = 500;
  std::string camera;
  std::string score = "inliers";
  std::uint64_t min_inliers = 0;
  std::string label;
};

// One descriptor set in memory, its records by name: of each, what verification uses (name, size
// and keypoints) and its descriptors packed for the matcher, which replace the stored ones.
struct Images {
  std::string name;  // of the file, for messages
  std::vector<ImageRecord> records;
  std::vector<BitMatrix> rows;
  std::unordered_map<std::string, std::size_t> by_name;

  std::size_t find(const std::string& image, const std::string& ranking, const char* role) const {
    const auto it = by_name.find(image);
    if (it == by_name.end())
      throw FormatError(ranking + ": " + role + " image '" + printable(image) + "' is not in " + name);
    return it->second;
  }
};

// Reads the rest of `reader`'s set, each record packed by `matcher`.
Images load(io::DescriptorReader& reader, const verify::Matcher& matcher) {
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

int RunVerify(int argc, char** argv) {
  cli::Tool tool("vpr-verify",
                 "Re-score the top K references of every query of a ranking by geometric verification: mutual\n"
                 "nearest-neighbour descriptor matches, a robust geometric model (OpenCV USAC or RANSAC), score =\n"
                 "inliers; writes a ranking (formats/ranking.md) one query at a time.");
  VerifyCli o;
  auto& app = tool.app();
  app.add_option("ranking", o.ranking, "ranking TSV to verify ('-' = stdin)")->capture_default_str();
  app.add_option("--queries", o.queries, "descriptor set holding the ranking's query images")->required();
  app.add_option("--database", o.database, "descriptor set holding the ranking's reference images")->required();
  app.add_option("-k,--top", o.top, "verify the K best references of each query (0 = all); the rest are dropped")
      ->capture_default_str();
  app.add_option("--model", o.model, "geometric model: homography, fundamental, essential (needs --camera), affine")
      ->capture_default_str();
  app.add_option("--estimator", o.estimator, "robust estimator: usac (OpenCV's USAC framework) or ransac")
      ->capture_default_str();
  CLI::Option* threshold = app.add_option(
      "--threshold", o.threshold, "descriptors match when their distance is <= T (overrides --threshold-ratio)");
  app.add_option("--threshold-ratio", o.threshold_ratio,
                 "match threshold as a fraction R of the compared length D (base bits, or the augmented length with "
                 "--with-cues): distance < floor(R * D), as in vpr-query")
      ->capture_default_str();
  app.add_option("--ratio", o.ratio,
                 "ratio test: keep a match only if its distance < R x the query descriptor's second nearest (0 = off; "
                 "DLoopDetector uses 0.6)")
      ->capture_default_str();
  app.add_flag("--with-cues", o.with_cues, "match on the augmented distance (cue bits included), not the base bits");
  app.add_option("--inlier-px", o.inlier_px, "maximum reprojection or epipolar error of an inlier, pixels")
      ->capture_default_str();
  app.add_option("--confidence", o.confidence, "the estimator's confidence")->capture_default_str();
  app.add_option("--max-iterations", o.max_iterations, "the estimator's iteration limit")->capture_default_str();
  app.add_option("--camera", o.camera, "with --model essential: the pinhole camera of both sets, fx,fy,cx,cy (pixels)");
  app.add_option("--score", o.score, "verified score: inliers, or fraction (inliers / query descriptors)")
      ->capture_default_str();
  app.add_option(
         "--min-inliers", o.min_inliers,
         "drop references with fewer inliers (the acceptance rule of a loop-closure detector: DLoopDetector 12, "
         "ORB-SLAM and RTAB-Map about 20)")
      ->capture_default_str();
  app.add_option("--label", o.label, "name of this run in legends and tables (metadata key 'label')");
  app.add_option("-o,--output", tool.common().output, "verified ranking TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    const int stdin_uses = (o.ranking == "-") + (o.queries == "-") + (o.database == "-");
    if (stdin_uses > 1) throw UsageError("only one of the ranking, --queries and --database can come from stdin");
    verify::Options opt;
    opt.model.model = verify::parse_model(o.model, "--model");
    opt.model.estimator = verify::parse_estimator(o.estimator, "--estimator");
    opt.model.inlier_px = o.inlier_px;
    opt.model.confidence = o.confidence;
    opt.model.max_iterations = o.max_iterations;
    if (!o.camera.empty()) opt.model.camera = verify::parse_camera(o.camera, "--camera");
    verify::check(opt.model);
    if (!(o.ratio >= 0 && o.ratio <= 1)) throw UsageError("--ratio must be in [0, 1]");
    opt.score = verify::parse_score(o.score, "--score");
    opt.seed = tool.common().seed;

    // Both layouts are known before any record is read; DB from Q's file is Q.
    const auto q_reader = io::open_reader(o.queries);
    const Header& layout = q_reader->header();
    const verify::Matcher matcher(layout, o.with_cues);
    std::unique_ptr<io::DescriptorReader> db_reader;
    if (o.database != o.queries) {
      db_reader = io::open_reader(o.database);
      if (!layout.same_layout(db_reader->header()))
        throw FormatError(q_reader->name() + ": descriptor layout " + layout.layout_string() +
                          " differs from the database's " + db_reader->header().layout_string() + " (" +
                          db_reader->name() + ")");
    }
    const Images q = load(*q_reader, matcher);
    const Images other = db_reader ? load(*db_reader, matcher) : Images();
    const Images& db = db_reader ? other : q;
    opt.match.with_cues = o.with_cues;
    opt.match.ratio = o.ratio;
    opt.match.threshold =
        threshold->count() > 0 ? o.threshold : search::threshold_from_ratio(o.threshold_ratio, matcher.distance_bits());

    eval::RankingReader ranking(o.ranking);
    nlohmann::json meta = ranking.meta();
    nlohmann::json params = opt.to_json();
    params["top"] = o.top;
    params["min_inliers"] = o.min_inliers;
    params["queries"] = q.name;
    params["database"] = db.name;
    meta["verify"] = params;
    if (!o.label.empty()) meta["label"] = o.label;
    if (!tool.common().no_history) {
      if (!meta.contains("history") || !meta["history"].is_array()) meta["history"] = nlohmann::json::array();
      meta["history"].push_back(to_json(tool.provenance(params)));
    }
    io::ByteSink out(tool.common().output);
    out.write(eval::ranking_preamble(meta));
    out.flush();

    auto bar = tool.progress("vpr-verify", "queries");
    const auto start = std::chrono::steady_clock::now();
    std::uint64_t queries = 0, pairs = 0, accepted = 0;
    const unsigned threads = tool.threads();
    parallel_ordered_stream<Work>(
        threads,
        [&](Work& w) {
          if (!ranking.next(w.input)) return false;
          w.query = q.find(w.input.query, ranking.name(), "query");
          const std::size_t n = o.top == 0 ? w.input.items.size() : std::min(o.top, w.input.items.size());
          for (std::size_t k = 0; k < n; ++k)
            w.references.push_back(db.find(w.input.items[k].reference, ranking.name(), "reference"));
          return true;
        },
        [&](Work& w) {
          const auto t0 = std::chrono::steady_clock::now();
          verify::Matcher::Scratch s;
          const ImageRecord& qr = q.records[w.query];
          std::vector<eval::RankedItem> scored;
          for (std::size_t k = 0; k < w.references.size(); ++k) {
            const std::size_t ref = w.references[k];
            const verify::PairResult r =
                verify::verify_pair(matcher, qr, q.rows[w.query], db.records[ref], db.rows[ref], opt, s);
            if (r.estimate.inliers < o.min_inliers) continue;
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
          out.write(eval::ranking_lines(w.output));
          out.flush();
          pairs += w.references.size();
          accepted += w.output.items.size();
          bar.update(++queries, std::nullopt);
        });
    // The input's summary (a shard's queries_digest) stays with the queries it describes.
    if (!ranking.summary().empty()) out.write(eval::ranking_summary(ranking.summary()));
    out.commit();
    bar.finish();
    const double seconds = seconds_since(start);
    char line[240];
    std::snprintf(line, sizeof line,
                  "%llu queries, %llu pairs verified, %llu kept in %.2f s (%.2f ms per pair); %s, threshold %u",
                  static_cast<unsigned long long>(queries), static_cast<unsigned long long>(pairs),
                  static_cast<unsigned long long>(accepted), seconds,
                  pairs > 0 ? 1e3 * seconds / static_cast<double>(pairs) : 0.0, o.model.c_str(), opt.match.threshold);
    tool.info(line);
  });
}

}  // namespace vpr::tools

// vpr-query: rank the database images of an index for every query image, or run the paper's
// incremental protocol on one sequence (docs/vpr-query.md, formats/ranking.md).
#include "query.hpp"

#include <chrono>
#include <cstdio>
#include <optional>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/protocol.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::tools {

namespace {

struct QueryCli {
  std::string input = "-";
  std::string index;
  std::string method;
  bool incremental = false;
  std::size_t every = 1;
  std::size_t min_gap = 0;
  std::uint32_t threshold = 0;
  double ratio = 0.1;
  std::string score;
  std::size_t top = 0;
  std::string label;
};

// A reader that passes its records through while it digests their content (search::ContentDigest).
class DigestingReader final : public io::DescriptorReader {
 public:
  explicit DigestingReader(std::unique_ptr<io::DescriptorReader> inner)
      : io::DescriptorReader(inner->name()), inner_(std::move(inner)) {}
  const Header& header() const override { return inner_->header(); }
  io::Encoding encoding() const override { return inner_->encoding(); }
  FormatVersion version() const override { return inner_->version(); }
  std::optional<std::uint64_t> image_count() const override { return inner_->image_count(); }
  bool next(ImageRecord& out) override {
    if (!inner_->next(out)) return false;
    digest.add(out);
    return true;
  }
  search::ContentDigest digest;

 private:
  std::unique_ptr<io::DescriptorReader> inner_;
};

}  // namespace

int RunQuery(int argc, char** argv) {
  cli::Tool tool("vpr-query",
                 "Rank the database images of an index for every query image and write the ranking TSV\n"
                 "(formats/ranking.md), one query at a time; or, with --incremental, run the paper's KITTI\n"
                 "protocol on one sequence (query each image against the earlier ones, then add it, then train).");
  QueryCli o;
  auto& app = tool.app();
  tool.add_input_option(o.input);
  app.add_option("-i,--index", o.index, "index file written by vpr-index ('-' = stdin)");
  app.add_flag("--incremental", o.incremental, "the incremental protocol on the input sequence (needs --method)");
  app.add_option("-m,--method", o.method,
                 "with --incremental: search method and parameters: " + search::methods_help());
  app.footer(search::methods_details());
  app.add_option("--every", o.every, "with --incremental: process every N-th image of the sequence")
      ->capture_default_str();
  app.add_option("--min-gap", o.min_gap,
                 "with --incremental: report no pair of images fewer than G sequence positions apart")
      ->capture_default_str();
  CLI::Option* threshold = app.add_option(
      "--threshold", o.threshold, "descriptors match when their distance is <= T (overrides --threshold-ratio)");
  app.add_option("--threshold-ratio", o.ratio,
                 "match threshold as a fraction R of the augmented descriptor length D: distance < floor(R * D), "
                 "the paper's tau")
      ->capture_default_str();
  app.add_option(
      "--score", o.score,
      "image score, where a method offers several (the first is the default; " + search::scores_help() + ")");
  app.add_option("-k,--top", o.top, "write only the K best references per query (0 = every reference that scored)")
      ->capture_default_str();
  app.add_option("--label", o.label, "name of this run in legends and tables (metadata key 'label')");
  app.add_option("-o,--output", tool.common().output, "ranking TSV ('-' = stdout)")->capture_default_str();

  return tool.run(argc, argv, [&] {
    if (o.incremental) {
      if (o.method.empty()) throw UsageError("--incremental needs --method SPEC");
      if (!o.index.empty()) throw UsageError("--incremental builds its own index; --index cannot be used with it");
      if (o.every == 0) throw UsageError("--every must be at least 1");
    } else {
      if (o.index.empty()) throw UsageError("give --index FILE, or --incremental --method SPEC");
      if (!o.method.empty()) throw UsageError("--method is for --incremental; the index file names its method");
      if (o.every != 1 || o.min_gap != 0) throw UsageError("--every and --min-gap are options of --incremental");
    }
    if (o.index == "-" && o.input == "-") throw UsageError("the index and the queries cannot both come from stdin");

    std::unique_ptr<search::Index> index;
    nlohmann::json build_info, shard;
    if (!o.incremental) {
      auto loaded = search::load_index(o.index);
      index = std::move(loaded.index);
      build_info = loaded.info;
      if (loaded.shard.count > 1) shard = loaded.shard.to_json();  // for vpr-merge
    }
    // A shard's ranking ends with the query set's content digest (vpr-merge compares it), taken as
    // the queries stream by.
    std::unique_ptr<io::DescriptorReader> reader = io::open_reader(o.input);
    DigestingReader* digesting = nullptr;
    if (!shard.is_null()) {
      auto wrapped = std::make_unique<DigestingReader>(std::move(reader));
      digesting = wrapped.get();
      reader = std::move(wrapped);
    }
    const Header& qh = reader->header();
    if (o.incremental)
      index = search::create_index(o.method, qh, tool.common().seed);
    else
      index->check_layout(qh, reader->name());

    const search::RankOptions opt = search::rank_options(
        *index, qh, threshold->count() > 0 ? std::optional<std::uint32_t>(o.threshold) : std::nullopt, o.ratio, o.score,
        tool.threads(), o.top);

    search::RankingRun run;
    run.incremental = o.incremental;
    run.incremental_options = {o.every, o.min_gap};
    run.index = io::display_name(o.index, false);
    run.index_info = build_info;
    run.label = o.label;
    run.shard = shard;
    if (!tool.common().no_history) run.entries.push_back(tool.provenance());
    nlohmann::json meta = search::ranking_metadata(*index, qh, opt.query, run);
    meta["top"] = o.top;  // formats/ranking.md sec. 4: what a score means and where the lists are cut
    io::ByteSink out(tool.common().output);
    out.write(eval::ranking_preamble(meta));
    out.flush();

    auto bar = tool.progress("vpr-query", "queries");
    const auto start = std::chrono::steady_clock::now();
    std::uint64_t queries = 0, pairs = 0;
    // Written query by query as the answers come, in input order.
    const search::AnswerFn write = [&](const search::Answer& a) {
      const eval::QueryResult result = eval::query_result(a.query.name, a.seconds, a.hits, index->images());
      out.write(eval::ranking_lines(result));
      out.flush();
      pairs += result.items.size();
      bar.update(++queries, o.incremental ? std::nullopt : reader->image_count());
    };
    if (o.incremental)
      search::rank_incremental(*reader, *index, opt, run.incremental_options, write);
    else
      search::rank_queries(*reader, *index, opt, write);
    if (digesting != nullptr) out.write(eval::ranking_summary({{"queries_digest", digesting->digest.hex()}}));
    out.commit();
    bar.finish();
    const double seconds = seconds_since(start);
    char line[200];
    std::snprintf(line, sizeof line, "%llu queries, %llu pairs in %.2f s (%.2f ms per query); threshold %u, score %s, ",
                  static_cast<unsigned long long>(queries), static_cast<unsigned long long>(pairs), seconds,
                  queries > 0 ? 1e3 * seconds / static_cast<double>(queries) : 0.0, opt.query.threshold,
                  opt.query.score.c_str());
    tool.info(line + index->spec());
  });
}

}  // namespace vpr::tools

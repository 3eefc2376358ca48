// vpr-index: build a search index from descriptor sets (docs/vpr-index.md, formats/index.md).
#include "index.hpp"

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/build.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::tools {

namespace {

// The progress of a build as bars on stderr: one per stage, labelled "vpr-index STAGE", each
// finished when the next starts or the build returns (after an error, only ended by a newline).
class StageBars {
 public:
  explicit StageBars(const cli::Tool& tool) : tool_(tool) {}
  search::StageFn stages() {
    return [this](const std::string& name, const std::string& unit) {
      finish();
      bar_.emplace(tool_.progress(name.empty() ? "vpr-index" : "vpr-index " + name, unit));
      return bar_->callback();
    };
  }
  void finish() {
    if (bar_) bar_->finish();
    bar_.reset();
  }

 private:
  const cli::Tool& tool_;
  std::optional<cli::ProgressBar> bar_;
};

// --train-vocabulary: every descriptor of the inputs (one image per record), hierarchical k-means.
void train_vocabulary_file(cli::Tool& tool, const std::vector<std::string>& inputs, const nlohmann::json& params) {
  const std::string& output = tool.common().output;
  if (!search::vocabulary_text(output)) tool.refuse_binary_terminal(output);
  StageBars bars(tool);
  const search::TrainedVocabulary v = search::train_vocabulary(inputs, params, output, tool.threads(), bars.stages());
  bars.finish();
  char line[256];
  std::snprintf(line, sizeof line,
                "vocabulary of %zu words (%zu nodes, k=%u, L=%u) from %zu images, %zu descriptors in %.2f s", v.words,
                v.nodes, v.k, v.levels, v.images, v.descriptors, v.seconds);
  tool.info(line + std::string(" over ") + v.layout);
}

// Builds and saves the indexes of the `selected` shards of `count` (count 1: the whole database to
// -o; `prefix`: shard I to PREFIX-I-of-N.vpri), then reports each.
void build(cli::Tool& tool, const std::vector<std::string>& inputs, const search::Method& method,
           const nlohmann::json& params, std::uint64_t count, const std::vector<std::uint64_t>& selected,
           bool prefix = false) {
  const auto output = [&](std::uint64_t shard) {
    return prefix ? search::shard_file(tool.common().output, shard, count) : tool.common().output;
  };
  StageBars bars(tool);
  search::BuildOptions options;
  options.threads = tool.threads();
  options.progress = bars.stages();
  options.open = [&](std::uint64_t shard) { return std::make_unique<io::ByteSink>(output(shard)); };
  options.history = [&](Header& h, const nlohmann::json& entry) { tool.add_history(h, entry); };
  const std::vector<search::Built> built = search::build_shards(inputs, method, params, count, selected, options);
  bars.finish();
  for (const search::Built& b : built) {
    const double per =
        b.descriptors > 0 ? static_cast<double>(b.memory_bytes) / static_cast<double>(b.descriptors) : 0.0;
    char line[256];
    std::snprintf(line, sizeof line,
                  "%zu images, %llu descriptors in %.2f s; %.1f MB in memory (%.1f bytes per descriptor): ", b.images,
                  static_cast<unsigned long long>(b.descriptors), b.seconds, static_cast<double>(b.memory_bytes) / 1e6,
                  per);
    tool.info((count > 1 ? output(b.shard) + ": " : std::string()) + line + b.spec + " over " + b.layout);
  }
}

}  // namespace

int RunIndex(int argc, char** argv) {
  cli::Tool tool("vpr-index",
                 "Build a search index over the descriptors of one or more descriptor sets (all of one layout)\n"
                 "and write it as an index file (formats/index.md) that vpr-query loads without rebuilding.");
  std::vector<std::string> inputs{"-"};
  std::string spec;
  auto& app = tool.app();
  app.add_option("inputs", inputs, "descriptor sets of the database images ('-' = stdin; encodings are detected)")
      ->capture_default_str();
  app.add_option("-m,--method", spec, "search method and parameters: " + search::methods_help())->required();
  app.footer(search::methods_details());
  app.add_option("-o,--output", tool.common().output, "index file ('-' = stdout)")->capture_default_str();
  bool train_vocabulary = false;
  std::string shard_arg;
  std::uint64_t shards = 0;
  app.add_option("--shard", shard_arg,
                 "build only shard I (0-based) of N of the database: the images at positions floor(I n / N) to "
                 "floor((I + 1) n / N) - 1 of the n input images in input order (reads the inputs twice; not stdin)");
  CLI::Option* shards_option = app.add_option(
      "--shards", shards, "build all N shards in one run, shard I to the file PREFIX-I-of-N.vpri for -o PREFIX");
  app.add_flag("--train-vocabulary", train_vocabulary,
               "with -m bow:...: train a vocabulary on the inputs and write it to -o instead of an index "
               "(formats/vocabulary.md; a name ending in .txt gets ORB-SLAM's text format)");

  return tool.run(argc, argv, [&] {
    auto [method, params] = search::parse_method_spec(spec, "--method", tool.common().seed);
    const bool bow = method->name == "bow";
    if (train_vocabulary) {
      if (!bow) throw UsageError("--train-vocabulary needs -m bow[:k=..,levels=..], not " + method->name);
      if (!params.at("vocabulary").get<std::string>().empty())
        throw UsageError("--train-vocabulary trains a vocabulary; -m must not name one (vocabulary=)");
      if (!shard_arg.empty() || shards != 0) throw UsageError("--train-vocabulary trains on every input; no --shard");
      train_vocabulary_file(tool, inputs, params);
      return;
    }
    if (shards_option->count() > 0 && (shards == 0 || shards > search::kMaxShards))
      throw UsageError("--shards " + std::to_string(shards) + ": the shard count must be in 1.." +
                       std::to_string(search::kMaxShards));
    if (shard_arg.empty() && shards == 0) {
      tool.refuse_binary_terminal(tool.common().output);
      build(tool, inputs, *method, params, 1, {0});
      return;
    }
    if (!shard_arg.empty() && shards != 0) throw UsageError("give --shard I/N or --shards N, not both");
    if (tool.common().output == "-") throw UsageError("sharded indexes are files: give -o");
    const std::string& output = tool.common().output;
    if (shards != 0 && (output.back() == '/' || std::filesystem::is_directory(output)))
      throw UsageError("--shards: -o " + output +
                       " is a folder; -o is the prefix of the shard files PREFIX-I-of-N.vpri (e.g. -o " +
                       (output.back() == '/' ? output : output + "/") + "db)");
    const auto [index, count] =
        shards != 0 ? std::pair<std::uint64_t, std::uint64_t>{0, shards} : search::parse_shard(shard_arg);
    std::vector<std::uint64_t> selected;
    if (shards != 0)
      for (std::uint64_t i = 0; i < count; ++i) selected.push_back(i);
    else
      selected.push_back(index);
    build(tool, inputs, *method, params, count, selected, shards != 0);
  });
}

}  // namespace vpr::tools

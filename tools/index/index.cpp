// vpr-index: build a search index from descriptor sets (docs/vpr-index.md, formats/index.md).
#include "index.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/bow.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include <sstream>

namespace vpr::tools {

namespace {

// The input descriptor sets, read in order with one progress bar: the first set's header is the
// layout; `check(header, name)` sees each further set's header before its records, `add(record,
// where)` every record with its place ("FILE record K"). Returns the names of the sets.
class InputSets {
 public:
  InputSets(const std::vector<std::string>& paths, const std::string& what) : paths_(paths) {
    if (paths_.empty()) throw UsageError("no descriptor set to " + what);
    first_ = io::open_reader(paths_.front());
    header_ = first_->header();
  }
  const Header& header() const { return header_; }

  // `label` names the progress bar; a second read() opens the inputs again (not for stdin).
  template <class Check, class Add>
  nlohmann::json read(cli::Tool& tool, Check check, Add add, const std::string& label = "vpr-index") {
    auto bar = tool.progress(label, "images");
    std::uint64_t done = 0;
    nlohmann::json names = nlohmann::json::array();
    for (std::size_t i = 0; i < paths_.size(); ++i) {
      auto reader = i == 0 && first_ ? std::move(first_) : io::open_reader(paths_[i]);
      names.push_back(reader->name());
      if (i > 0) check(reader->header(), reader->name());
      ImageRecord record;
      for (std::uint64_t k = 0; reader->next(record); ++k) {
        add(record, reader->name() + ": record " + std::to_string(k));
        bar.update(++done, std::nullopt);
      }
    }
    bar.finish();
    return names;
  }

 private:
  std::vector<std::string> paths_;
  std::unique_ptr<io::DescriptorReader> first_;
  Header header_;
};

// --train-vocabulary: every descriptor of the inputs (one image per record), hierarchical k-means.
void train_vocabulary_file(cli::Tool& tool, const std::vector<std::string>& inputs, const nlohmann::json& params) {
  const std::string& output = tool.common().output;
  const bool text = output.size() > 4 && output.compare(output.size() - 4, 4, ".txt") == 0;
  if (!text) tool.refuse_binary_terminal(output);
  InputSets sets(inputs, "train on");
  const Header& header = sets.header();
  const search::Metric metric(header);
  BitMatrix rows(metric.row_words() * 64);
  std::vector<std::uint64_t> offsets{0};
  const auto start = std::chrono::steady_clock::now();
  sets.read(
      tool,
      [&](const Header& other, const std::string& name) {
        if (!header.same_layout(other))
          throw FormatError(name + ": descriptor layout " + other.layout_string() + " differs from " +
                            header.layout_string());
      },
      [&](const ImageRecord& record, const std::string&) {
        metric.append(record, rows);
        offsets.push_back(rows.rows());
      });
  search::bow::TrainOptions o;
  o.k = static_cast<std::uint32_t>(params.at("k").get<std::int64_t>());
  o.levels = static_cast<std::uint32_t>(params.at("levels").get<std::int64_t>());
  o.weighting = search::bow::parse_weighting(params.at("weighting").get<std::string>());
  o.scoring = search::bow::parse_scoring(params.at("scoring").get<std::string>());
  o.seed = static_cast<std::uint64_t>(params.at("seed").get<std::int64_t>());
  o.threads = tool.threads();
  auto training = tool.progress("vpr-index vocabulary", "descriptors");
  o.progress = training.callback();
  const search::bow::Vocabulary voc =
      search::bow::Vocabulary::train(metric, header.layout_string(), rows.data(), rows.rows(), offsets, o);
  training.finish();
  if (text) {
    std::ostringstream out;
    voc.write_text(out, metric);
    io::ByteSink sink(output);
    sink.write(out.str());
    sink.commit();
  } else {
    voc.save(output);
  }
  const double seconds = seconds_since(start);
  char line[256];
  std::snprintf(line, sizeof line,
                "vocabulary of %zu words (%zu nodes, k=%u, L=%u) from %zu images, %zu descriptors in %.2f s",
                voc.words(), voc.nodes(), voc.k(), voc.levels(), offsets.size() - 1, rows.rows(), seconds);
  tool.info(line + std::string(" over ") + header.layout_string());
}

// "I/N" of --shard: two unsigned integers, I < N.
std::pair<std::uint64_t, std::uint64_t> parse_shard(const std::string& text) {
  const auto slash = text.find('/');
  const auto i = slash == std::string::npos ? std::nullopt : parse_number<std::uint64_t>(text.substr(0, slash));
  const auto n = slash == std::string::npos ? std::nullopt : parse_number<std::uint64_t>(text.substr(slash + 1));
  if (!i || !n || *n == 0 || *n > search::kMaxShards)
    throw UsageError("--shard '" + text + "' is not I/N with shard count N in 1.." +
                     std::to_string(search::kMaxShards));
  if (*i >= *n) throw UsageError("--shard " + text + ": shards are numbered 0 to " + std::to_string(*n - 1));
  return {*i, *n};
}

// The file of shard `i` of `n` for --shards with -o PREFIX.
std::string shard_file(const std::string& prefix, std::uint64_t i, std::uint64_t n) {
  return prefix + "-" + std::to_string(i) + "-of-" + std::to_string(n) + ".vpri";
}

// Builds and saves the indexes of the `selected` shards of `count` (count 1: the whole database to
// -o). Sharded, the inputs are read twice: first every name (the image count and digest that define
// the blocks, formats/index.md sec. 2.1), then the records of the selected blocks.
void build(cli::Tool& tool, const std::vector<std::string>& inputs, const search::Method& method,
           const nlohmann::json& params, std::uint64_t count, const std::vector<std::uint64_t>& selected,
           bool prefix = false) {
  if (count > 1)
    for (const std::string& input : inputs) {
      if (io::is_std_stream(input)) throw UsageError("a sharded index reads its inputs twice: give files, not stdin");
      std::error_code ec;  // a missing file fails when opened, naming it
      if (std::filesystem::exists(input, ec) && !std::filesystem::is_regular_file(input, ec))
        throw UsageError(input + ": a sharded index reads its inputs twice: give regular files, not a pipe or device");
    }
  // The first set's layout is the index's; every further set must have it too.
  InputSets sets(inputs, "index");
  Header header = sets.header();
  std::vector<std::unique_ptr<search::Index>> indexes;
  for (std::size_t k = 0; k < selected.size(); ++k) indexes.push_back(method.create(params, header));
  const auto check = [&](const Header& other, const std::string& name) { indexes.front()->check_layout(other, name); };
  UniqueNames names;  // rankings name images, so names are unique across the inputs
  search::ImageDigest digest;
  search::ContentDigest content;
  std::uint64_t total = 0;
  nlohmann::json input_names;
  std::vector<double> seconds(selected.size(), 0.0);
  if (count > 1) {
    input_names = sets.read(
        tool, check,
        [&](const ImageRecord& record, const std::string& where) {
          names.add(record.name, where);
          digest.add(record.name);
          content.add(record);
          ++total;
        },
        "vpr-index names");
  }
  // The database positions of each selected shard; a record goes to the shard whose block holds it.
  std::vector<std::pair<std::uint64_t, std::uint64_t>> blocks;
  for (std::uint64_t s : selected) blocks.push_back(search::shard_block(s, count, total));
  std::uint64_t position = 0;
  const auto start = std::chrono::steady_clock::now();
  const nlohmann::json read_names = sets.read(tool, check, [&](const ImageRecord& record, const std::string& where) {
    const std::uint64_t p = position++;
    if (count == 1) {
      names.add(record.name, where);
      content.add(record);
      indexes.front()->add(record);
      return;
    }
    for (std::size_t k = 0; k < blocks.size(); ++k)
      if (p >= blocks[k].first && p < blocks[k].second) {
        const auto t0 = std::chrono::steady_clock::now();
        indexes[k]->add(record);
        seconds[k] += seconds_since(t0);
      }
  });
  if (count == 1) input_names = read_names;
  if (position != total && count > 1)
    throw FormatError("the inputs changed while vpr-index read them (" + std::to_string(total) + " images, then " +
                      std::to_string(position) + ")");
  // Each index is written to a temporary file as soon as it is trained; the files are committed
  // together after the last: a failure (a training error, a file that cannot be created, a full disk)
  // leaves none of them (docs/design.md sec. 7).
  std::vector<std::unique_ptr<io::ByteSink>> sinks;
  std::vector<std::string> lines;
  for (std::size_t k = 0; k < selected.size(); ++k) {
    search::Index& index = *indexes[k];
    const std::string label =
        count > 1 ? "vpr-index training shard " + std::to_string(selected[k]) : "vpr-index training";
    auto training = tool.progress(label, "descriptors");
    bool reported = false;  // a method that reports no progress (bf, a bow vocabulary file) draws no bar
    const ProgressFn bar = training.callback();
    const auto t0 = std::chrono::steady_clock::now();
    index.train({tool.threads(), [&](std::uint64_t done, std::optional<std::uint64_t> all) {
                   reported = true;
                   bar(done, all);
                 }});
    if (reported) training.finish();
    seconds[k] += seconds_since(t0);
    if (count == 1) seconds[k] = seconds_since(start);
    search::ShardInfo shard = search::whole_database(index.images());
    shard.content = content.hex();
    nlohmann::json entry = {{"inputs", input_names},
                            {"method", index.spec()},
                            {"images", index.images().size()},
                            {"descriptors", index.descriptors()}};
    if (count > 1) {
      shard = search::ShardInfo{selected[k], count, blocks[k].first, total, digest.hex(), content.hex()};
      entry["shard"] = shard.to_json();
    }
    Header h = header;
    tool.add_history(h, entry);
    const std::string output = prefix ? shard_file(tool.common().output, selected[k], count) : tool.common().output;
    sinks.push_back(std::make_unique<io::ByteSink>(output));
    search::write_index(index, h, seconds[k], *sinks.back(), shard);
    sinks.back()->finish();  // closed until the commit: thousands of shards hold no descriptors

    const double per = index.descriptors() > 0
                           ? static_cast<double>(index.memory_bytes()) / static_cast<double>(index.descriptors())
                           : 0.0;
    char line[256];
    std::snprintf(line, sizeof line,
                  "%zu images, %llu descriptors in %.2f s; %.1f MB in memory (%.1f bytes per descriptor): ",
                  index.images().size(), static_cast<unsigned long long>(index.descriptors()), seconds[k],
                  static_cast<double>(index.memory_bytes()) / 1e6, per);
    lines.push_back((count > 1 ? output + ": " : std::string()) + line + index.spec() + " over " +
                    header.layout_string());
  }
  io::ByteSink::commit_together(sinks);  // a signal comes before the first rename or after the last
  for (const std::string& line : lines) tool.info(line);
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
        shards != 0 ? std::pair<std::uint64_t, std::uint64_t>{0, shards} : parse_shard(shard_arg);
    std::vector<std::uint64_t> selected;
    if (shards != 0)
      for (std::uint64_t i = 0; i < count; ++i) selected.push_back(i);
    else
      selected.push_back(index);
    build(tool, inputs, *method, params, count, selected, shards != 0);
  });
}

}  // namespace vpr::tools

// vpr-index: build a search index from descriptor sets (docs/vpr-index.md, formats/index.md).
#include "index.hpp"

#include <chrono>
#include <cstdio>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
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

  template <class Check, class Add>
  nlohmann::json read(cli::Tool& tool, Check check, Add add) {
    auto bar = tool.progress("vpr-index", "images");
    std::uint64_t done = 0;
    nlohmann::json names = nlohmann::json::array();
    for (std::size_t i = 0; i < paths_.size(); ++i) {
      auto reader = i == 0 ? std::move(first_) : io::open_reader(paths_[i]);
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
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  char line[256];
  std::snprintf(line, sizeof line,
                "vocabulary of %zu words (%zu nodes, k=%u, L=%u) from %zu images, %zu descriptors in %.2f s",
                voc.words(), voc.nodes(), voc.k(), voc.levels(), offsets.size() - 1, rows.rows(), seconds);
  tool.info(line + std::string(" over ") + header.layout_string());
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
  app.add_flag("--train-vocabulary", train_vocabulary,
               "with -m bow:...: train a vocabulary on the inputs and write it to -o instead of an index "
               "(formats/vocabulary.md; a name ending in .txt gets ORB-SLAM's text format)");

  return tool.run(argc, argv, [&] {
    auto [method, params] = search::parse_method_spec(spec, "--method");
    const bool bow = method->name == "bow";
    search::apply_seed(params, tool.common().seed);
    if (train_vocabulary) {
      if (!bow) throw UsageError("--train-vocabulary needs -m bow[:k=..,levels=..], not " + method->name);
      if (!params.at("vocabulary").get<std::string>().empty())
        throw UsageError("--train-vocabulary trains a vocabulary; -m must not name one (vocabulary=)");
      train_vocabulary_file(tool, inputs, params);
      return;
    }
    tool.refuse_binary_terminal(tool.common().output);
    // The first set's layout is the index's; every further set must have it too.
    InputSets sets(inputs, "index");
    Header header = sets.header();
    const std::unique_ptr<search::Index> index = method->create(params, header);
    UniqueNames names;  // rankings name images, so names are unique across the inputs
    const auto start = std::chrono::steady_clock::now();
    const nlohmann::json input_names = sets.read(
        tool, [&](const Header& other, const std::string& name) { index->check_layout(other, name); },
        [&](const ImageRecord& record, const std::string& where) {
          names.add(record.name, where);
          index->add(record);
        });
    auto training = tool.progress("vpr-index training", "descriptors");
    bool reported = false;  // a method that reports no progress (bf, a bow vocabulary file) draws no bar
    const ProgressFn bar = training.callback();
    index->train({tool.threads(), [&](std::uint64_t done, std::optional<std::uint64_t> total) {
                    reported = true;
                    bar(done, total);
                  }});
    if (reported) training.finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    tool.add_history(header, {{"inputs", input_names},
                              {"method", index->spec()},
                              {"images", index->images().size()},
                              {"descriptors", index->descriptors()}});
    search::save_index(*index, header, seconds, tool.common().output);

    const double per = index->descriptors() > 0
                           ? static_cast<double>(index->memory_bytes()) / static_cast<double>(index->descriptors())
                           : 0.0;
    char line[256];
    std::snprintf(line, sizeof line,
                  "%zu images, %llu descriptors in %.2f s; %.1f MB in memory (%.1f bytes per descriptor): ",
                  index->images().size(), static_cast<unsigned long long>(index->descriptors()), seconds,
                  static_cast<double>(index->memory_bytes()) / 1e6, per);
    tool.info(line + index->spec() + " over " + header.layout_string());
  });
}

}  // namespace vpr::tools

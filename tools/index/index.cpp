// vpr-index: build a search index from descriptor sets (docs/vpr-index.md, formats/index.md).
#include "index.hpp"

#include <chrono>
#include <cstdio>
#include <unordered_map>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/bow.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

#include <sstream>

namespace vpr::tools {

namespace {

// --train-vocabulary: every descriptor of the inputs (one image per record), hierarchical k-means.
void train_vocabulary_file(cli::Tool& tool, const std::vector<std::string>& inputs, const nlohmann::json& params) {
  const std::string& output = tool.common().output;
  const bool text = output.size() > 4 && output.compare(output.size() - 4, 4, ".txt") == 0;
  if (!text) tool.refuse_binary_terminal(output);
  if (inputs.empty()) throw UsageError("no descriptor set to train on");
  auto first = io::open_reader(inputs.front());
  const Header header = first->header();
  const search::Metric metric(header);
  BitMatrix rows(metric.row_words() * 64);
  std::vector<std::uint64_t> offsets{0};
  auto bar = tool.progress("vpr-index", "images");
  std::uint64_t done = 0;
  const auto start = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < inputs.size(); ++i) {
    auto reader = i == 0 ? std::move(first) : io::open_reader(inputs[i]);
    if (i > 0 && !header.same_layout(reader->header()))
      throw FormatError(reader->name() + ": descriptor layout " + reader->header().layout_string() + " differs from " +
                        header.layout_string());
    ImageRecord record;
    while (reader->next(record)) {
      metric.append(record, rows);
      offsets.push_back(rows.rows());
      bar.update(++done, std::nullopt);
    }
  }
  bar.finish();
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
  std::snprintf(line, sizeof line, "vocabulary of %zu words (%zu nodes, k=%u, L=%u) from %zu images, %zu descriptors in %.2f s",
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
    if (inputs.empty()) throw UsageError("no descriptor set to index");
    auto first = io::open_reader(inputs.front());
    Header header = first->header();
    const std::unique_ptr<search::Index> index = method->create(params, header);
    std::unordered_map<std::string, std::string> seen;  // image name -> where it was first seen
    auto bar = tool.progress("vpr-index", "images");
    const auto start = std::chrono::steady_clock::now();
    std::uint64_t done = 0;
    nlohmann::json input_names = nlohmann::json::array();
    for (std::size_t i = 0; i < inputs.size(); ++i) {
      auto reader = i == 0 ? std::move(first) : io::open_reader(inputs[i]);
      input_names.push_back(reader->name());
      if (i > 0) index->check_layout(reader->header(), reader->name());
      ImageRecord record;
      for (std::uint64_t k = 0; reader->next(record); ++k) {
        const std::string where = reader->name() + " record " + std::to_string(k);
        const auto [it, fresh] = seen.emplace(record.name, where);
        if (!fresh)
          throw FormatError(where + ": image name '" + record.name + "' was already added (" + it->second +
                            "); rankings name images, so names must be unique");
        index->add(record);
        bar.update(++done, std::nullopt);
      }
    }
    if (bow) {
      auto training = tool.progress("vpr-index vocabulary", "descriptors");
      search::bow::configure_training(*index, tool.threads(), training.callback());
      index->train();
      if (params.at("vocabulary").get<std::string>().empty()) training.finish();
    } else {
      index->train();
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    bar.finish();
    tool.add_history(header, {{"inputs", input_names},
                              {"method", index->spec()},
                              {"images", index->images().size()},
                              {"descriptors", index->descriptors()}});
    search::save_index(*index, header, seconds, tool.common().output);

    const double per = index->descriptors() > 0 ? static_cast<double>(index->memory_bytes()) / static_cast<double>(index->descriptors()) : 0.0;
    char line[256];
    std::snprintf(line, sizeof line, "%zu images, %llu descriptors in %.2f s; %.1f MB in memory (%.1f bytes per descriptor): ",
                  index->images().size(), static_cast<unsigned long long>(index->descriptors()), seconds,
                  static_cast<double>(index->memory_bytes()) / 1e6, per);
    tool.info(line + index->spec() + " over " + header.layout_string());
  });
}

}  // namespace vpr::tools

// vpr-index: build a search index from descriptor sets (docs/vpr-index.md, formats/index.md).
#include "index.hpp"

#include <chrono>
#include <cstdio>
#include <unordered_map>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::tools {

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

  return tool.run(argc, argv, [&] {
    auto [method, params] = search::parse_method_spec(spec, "--method");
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
    index->train();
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

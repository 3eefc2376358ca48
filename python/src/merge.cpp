// vpr.merge (docs/python.md): eval::merge_rankings, as vpr-merge, on ranking files or TSV texts.
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/stl.h>

#include <vpr/core/utc_time.hpp>
#include <vpr/core/version.hpp>
#include <vpr/eval/merge.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>

#include "bindings.hpp"

namespace vpr::python {

namespace {

// `rankings`: (name, TSV text) of a Ranking, (path, None) of a file. The merged ranking's TSV, with
// this call in its history (the Python side parses it into a Ranking).
std::string merge(const std::vector<std::pair<std::string, std::optional<std::string>>>& rankings, std::size_t top) {
  py::gil_scoped_release release;
  std::vector<std::unique_ptr<eval::RankingReader>> readers;
  for (const auto& [name, text] : rankings)
    readers.push_back(text ? std::make_unique<eval::RankingReader>(
                                 std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, *text, name))
                           : std::make_unique<eval::RankingReader>(name));
  std::string body;
  nlohmann::json meta =
      eval::merge_rankings(readers, top, [&](const eval::QueryResult& q) { body += eval::ranking_lines(q); });
  ProvenanceEntry entry;
  entry.program = "vpr.merge";
  entry.version = kVersion;
  entry.time = utc_now();
  entry.details = {{"inputs", meta["merged"]["inputs"]}, {"top", top}};
  if (!meta.contains("history") || !meta["history"].is_array()) meta["history"] = nlohmann::json::array();
  meta["history"].push_back(to_json(entry));
  return eval::ranking_preamble(meta) + body;
}

}  // namespace

void bind_merge(py::module_& m) { m.def("_merge", &merge); }

}  // namespace vpr::python

// vpr.verify (docs/python.md): verify::rerank, as vpr-verify, on a ranking file or TSV text and
// descriptor sets in memory or in files.
#include <memory>
#include <optional>
#include <string>

#include <pybind11/stl.h>

#include <vpr/core/utc_time.hpp>
#include <vpr/core/version.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/verify/rerank.hpp>

#include "bindings.hpp"

namespace vpr::python {

namespace {

// A reader of `set`: a DescriptorSet (named `role` in messages) or a path.
std::unique_ptr<io::DescriptorReader> reader_of(const py::object& set, const char* role) {
  if (py::isinstance<Set>(set)) return std::make_unique<SetReader>(set.cast<const Set&>(), role);
  return io::open_reader(set.cast<std::string>());
}

// `ranking`: (name, TSV text) of a Ranking, (path, None) of a file. `database` None: the query set.
// The verified ranking's TSV, with this call in its history (the Python side parses it).
std::string verify(const std::pair<std::string, std::optional<std::string>>& ranking, const py::object& queries,
                   const py::object& database, verify::Request request, const std::string& label) {
  request.threads = threads_or_cores(request.threads);
  verify::RerankOptions options = verify::rerank_options(request);
  const bool same = database.is_none() || database.is(queries) ||
                    (!py::isinstance<Set>(queries) && !py::isinstance<Set>(database) &&
                     queries.cast<std::string>() == database.cast<std::string>());
  const auto q = reader_of(queries, "queries");
  const auto db = same ? nullptr : reader_of(database, "database");
  py::gil_scoped_release release;
  const verify::Sets sets = verify::load_sets(*q, db.get(), request.with_cues);
  options.pair.match.threshold = verify::match_threshold(request, sets.matcher);
  eval::RankingReader reader(
      ranking.second ? std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, *ranking.second, ranking.first)
                     : eval::RankingReader::open_source(ranking.first));
  const nlohmann::json params = verify::rerank_params(options, sets);
  std::string out = eval::ranking_preamble(verify::rerank_meta(
      reader.meta(), params, label, ProvenanceEntry{"vpr.verify", kVersion, {}, utc_now(), params}));
  verify::rerank(reader, sets, options, [&](const eval::QueryResult& r) { out += eval::ranking_lines(r); });
  if (!reader.summary().empty()) out += eval::ranking_summary(reader.summary());
  return out;
}

}  // namespace

void bind_verify(py::module_& m) {
  py::class_<verify::Request>(m, "_VerifyArgs")
      .def(py::init([](std::size_t top, std::string model, std::string estimator,
                       std::optional<std::uint32_t> threshold, double threshold_ratio, double ratio, bool with_cues,
                       double inlier_px, double confidence, int max_iterations, std::string camera, std::string score,
                       std::uint64_t min_inliers, std::uint64_t seed, unsigned threads) {
        return verify::Request{top,
                               std::move(model),
                               std::move(estimator),
                               threshold,
                               threshold_ratio,
                               ratio,
                               with_cues,
                               inlier_px,
                               confidence,
                               max_iterations,
                               std::move(camera),
                               std::move(score),
                               min_inliers,
                               seed,
                               threads};
      }));
  m.def("_verify", &verify);
}

}  // namespace vpr::python

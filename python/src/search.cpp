// The search and evaluation half of the module: Index, rankings, the incremental protocol, ground
// truth, the metrics document; and the module itself.
#include <chrono>
#include <limits>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <unordered_set>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/core/version.hpp>
#include <vpr/eval/ground_truth.hpp>
#include <vpr/eval/metrics.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/search/build.hpp>
#include <vpr/search/index_file.hpp>
#include <vpr/search/protocol.hpp>
#include <vpr/search/registry.hpp>

#include "bindings.hpp"

namespace vpr::python {

namespace {

template <class T>
py::array_t<T> array(const std::vector<T>& v) {
  return py::array_t<T>(static_cast<py::ssize_t>(v.size()), v.data());
}

// A ranking as its TSV's columns (formats/ranking.md): one row per data line, a query without hits
// one row with reference '-'. The Python side makes the structured array.
struct Columns {
  std::vector<std::string> query, reference;
  std::vector<std::uint64_t> rank, matches;
  std::vector<double> score, seconds;
  void add(const eval::QueryResult& r) {
    const auto row = [&](std::uint64_t k, const std::string& ref, double s, std::uint64_t m) {
      query.push_back(r.query);
      rank.push_back(k);
      reference.push_back(ref);
      score.push_back(s);
      matches.push_back(m);
      seconds.push_back(r.seconds);
    };
    if (r.items.empty()) row(0, "-", std::numeric_limits<double>::quiet_NaN(), 0);
    for (const auto& i : r.items) row(i.rank, i.reference, i.score, i.matches);
  }
  py::tuple to_python_columns(const nlohmann::json& meta) const {
    return py::make_tuple(to_python(meta), query, array(rank), reference, array(score), array(matches), array(seconds));
  }
};

// One query's rows from its answer.
void add_answer(Columns& c, const search::Index& index, const search::Answer& a) {
  c.add(eval::query_result(a.query.name, a.seconds, a.hits, index.images()));
}

// The TSV of a ranking given as columns (Ranking.to_tsv): the `#!` metadata, then each query's lines.
std::string ranking_tsv(const py::dict& meta, const std::vector<std::string>& query,
                        const std::vector<std::uint64_t>& rank, const std::vector<std::string>& reference,
                        const std::vector<double>& score, const std::vector<std::uint64_t>& matches,
                        const std::vector<double>& seconds) {
  const std::size_t n = query.size();
  if (rank.size() != n || reference.size() != n || score.size() != n || matches.size() != n || seconds.size() != n)
    throw UsageError("ranking: every column needs one entry per row");
  std::string out = eval::ranking_preamble(from_python(meta));
  std::unordered_set<std::string_view> done;  // a query's rows are contiguous, as the reader wants them
  for (std::size_t i = 0; i < n;) {
    const std::string where = "ranking: row " + std::to_string(i) + " (query '" + printable(query[i]) + "')";
    if (!done.insert(query[i]).second)
      throw FormatError(where + ": the rows of a query must be contiguous (an earlier row has it)");
    eval::QueryResult r{query[i], {}, seconds[i]};
    std::size_t j = i, empty = 0;
    for (; j < n && query[j] == query[i]; ++j) {
      if (seconds[j] != seconds[i] && !(std::isnan(seconds[j]) && std::isnan(seconds[i])))
        throw FormatError(where + ": seconds differ between its rows (row " + std::to_string(j) +
                          "); a query's lines share its time");
      if (reference[j] == "-") {
        ++empty;
      } else {
        r.items.push_back({rank[j], reference[j], score[j], matches[j]});
      }
    }
    if (empty > 1 || (empty == 1 && !r.items.empty()))
      throw FormatError(where + ": a query without hits has one row with reference '-', and no other");
    out += eval::ranking_lines(r);
    i = j;
  }
  return out;
}

py::tuple ranking_columns(const eval::Ranking& rk) {
  Columns c;
  for (const auto& q : rk.queries) c.add(q);
  return c.to_python_columns(rk.meta);
}

struct RankArgs {
  std::size_t top = 0;
  std::optional<std::uint32_t> threshold;
  double threshold_ratio = 0.1;
  std::string score;
  unsigned threads = 0;
  std::string label;
};

search::RankOptions rank_options(const search::Index& index, const Header& queries, const RankArgs& a) {
  return search::rank_options(index, queries, a.threshold, a.threshold_ratio, a.score, threads_or_cores(a.threads),
                              a.top);
}

// An index of any method (search/registry), built from sets or loaded from a file. Queries from
// several Python threads run at once; add and train wait for them (and they for add and train).
class PyIndex {
 public:
  explicit PyIndex(std::string spec, std::uint64_t seed) : spec_(std::move(spec)), seed_(seed) {
    search::parse_method_spec(spec_, "method", seed_);  // a bad spec or seed fails here, before any set is added
  }
  explicit PyIndex(search::LoadedIndex loaded, const std::string& path)
      : index_(std::move(loaded.index)),
        header_(std::move(loaded.header)),
        info_(std::move(loaded.info)),
        name_(io::display_name(path, false)),
        index_from_file_(true) {
    spec_ = index_->spec();
    if (info_.contains("build_seconds") && info_["build_seconds"].is_number())
      build_seconds_ = info_["build_seconds"].get<double>();
    restore_names();
  }

  // All of `set` or none of it: everything that can refuse it (the layout, each record as a reader
  // checks it, names new to the index and unique, the index's image and descriptor counts) is checked
  // before the index changes. What can still fail while adding (memory) leaves the index unusable
  // rather than holding part of the set.
  void add(const Set& set) {
    py::gil_scoped_release release;
    std::unique_lock lock(mutex_);
    const auto start = std::chrono::steady_clock::now();
    if (!broken_.empty()) throw Error(broken_);
    std::unique_ptr<search::Index> created;  // the first set's index, kept only if the set is added
    if (!index_) {
      created = search::create_index(spec_, set.header, seed_, "method");
    } else {
      index_->check_layout(set.header, "the added set");
    }
    search::Index& index = created ? *created : *index_;
    const std::size_t before = index.images().size();
    if (set.images.size() > std::numeric_limits<std::uint32_t>::max() - before)
      throw UsageError("an index holds at most 2^32 - 1 images: it has " + std::to_string(before) + ", the set adds " +
                       std::to_string(set.images.size()));
    try {
      SetReader check(set, "the added set");
      ImageRecord record;
      for (std::size_t k = 0; check.next(record); ++k) {
        names_.add(record.name,
                   "image " + std::to_string(k) + " of the added set (index image " + std::to_string(before + k) + ")");
        if (record.size() > std::numeric_limits<std::uint32_t>::max())
          throw FormatError("image " + std::to_string(k) + " of the added set: too many descriptors for one image");
      }
    } catch (...) {
      restore_names();
      throw;
    }
    std::size_t k = 0;
    try {
      for (; k < set.images.size(); ++k) index.add(set.record(k));
    } catch (const std::exception& e) {
      if (created) {  // the new index is dropped: the Index stays empty
        restore_names();
        throw;
      }
      broken_ = "the index is unusable: adding a set failed after " + std::to_string(k) + " of its " +
                std::to_string(set.images.size()) + " images (" + e.what() + "); make a new one";
      throw Error(broken_);
    }
    if (created) {
      index_ = std::move(created);
      header_ = set.header;
    }
    build_seconds_ += seconds_since(start);
  }
  void train(unsigned threads) {
    py::gil_scoped_release release;
    std::unique_lock lock(mutex_);
    const auto start = std::chrono::steady_clock::now();
    built().train({threads_or_cores(threads), {}});
    build_seconds_ += seconds_since(start);
  }
  py::tuple query(const Set& set, const RankArgs& args) const {
    Columns c;
    nlohmann::json meta;
    {
      py::gil_scoped_release release;
      std::shared_lock lock(mutex_);
      const search::Index& index = built();
      index.check_layout(set.header, "the query set");
      const search::RankOptions opt = rank_options(index, set.header, args);
      search::RankingRun run;
      run.index = name_;
      run.index_info = index_from_file_ ? info_ : nlohmann::json{{"build_seconds", build_seconds_}};
      run.label = args.label;
      meta = search::ranking_metadata(index, set.header, opt.query, run);
      SetReader reader(set, "the query set");
      search::rank_queries(reader, index, opt, [&](const search::Answer& a) { add_answer(c, index, a); });
    }
    return c.to_python_columns(meta);
  }
  void save(const std::string& path) const {
    py::gil_scoped_release release;
    std::shared_lock lock(mutex_);
    search::save_index(built(), header_, build_seconds_, path);
  }
  const search::Index& built() const {
    if (!broken_.empty()) throw Error(broken_);
    if (!index_) throw UsageError("the index is empty: add a descriptor set first");
    return *index_;
  }
  search::Index& built() {
    if (!broken_.empty()) throw Error(broken_);
    if (!index_) throw UsageError("the index is empty: add a descriptor set first");
    return *index_;
  }
  std::string spec() const { return index_ ? index_->spec() : spec_; }
  const Header& header() const { return header_; }

 private:
  std::unique_ptr<search::Index> index_;
  Header header_;  // the first added set's (with its history), or the file's
  nlohmann::json info_ = nlohmann::json::object();
  std::string spec_;
  std::uint64_t seed_ = 0;
  std::string name_ = "python";
  bool index_from_file_ = false;
  double build_seconds_ = 0;
  // Image names of the index (rankings name images: unique across the added sets and a loaded file's).
  void restore_names() {
    names_ = UniqueNames();
    if (index_)
      for (std::size_t p = 0; p < index_->images().size(); ++p)
        names_.add(index_->images()[p].name, "index image " + std::to_string(p));
  }

  UniqueNames names_;
  std::string broken_;  // why the index is unusable (an add that failed part-way), or empty
  mutable std::shared_mutex mutex_;
};

py::tuple incremental(const Set& sequence, const std::string& method, std::size_t every, std::size_t min_gap,
                      const RankArgs& args, std::uint64_t seed) {
  if (every == 0) throw UsageError("every must be at least 1");
  Columns c;
  nlohmann::json meta;
  {
    py::gil_scoped_release release;
    const auto index = search::create_index(method, sequence.header, seed, "method");
    search::RankOptions opt = rank_options(*index, sequence.header, args);
    search::RankingRun run;
    run.incremental = true;
    run.incremental_options = {every, min_gap};
    run.label = args.label;
    meta = search::ranking_metadata(*index, sequence.header, opt.query, run);
    SetReader reader(sequence, "the sequence");
    search::rank_incremental(reader, *index, opt, run.incremental_options,
                             [&](const search::Answer& a) { add_answer(c, *index, a); });
  }
  return c.to_python_columns(meta);
}

// vpr-index --shards from Python: the shards `selected` of `count` over the descriptor set files
// `inputs`, written to PREFIX-I-of-N.vpri together or not at all; returns the files.
std::vector<std::string> build_shards(const std::vector<std::string>& inputs, const std::string& method,
                                      std::uint64_t count, const std::string& prefix,
                                      std::optional<std::vector<std::uint64_t>> selected, std::uint64_t seed,
                                      unsigned threads) {
  py::gil_scoped_release release;
  if (count == 0 || count > search::kMaxShards)
    throw UsageError("shards " + std::to_string(count) + ": the shard count must be in 1.." +
                     std::to_string(search::kMaxShards));
  std::vector<std::uint64_t> shards;
  if (selected) {
    shards = *selected;
  } else {
    for (std::uint64_t i = 0; i < count; ++i) shards.push_back(i);
  }
  if (shards.empty()) throw UsageError("only: give at least one shard");
  for (std::uint64_t s : shards)
    if (s >= count)
      throw UsageError("only: shards are numbered 0 to " + std::to_string(count - 1) + ", not " + std::to_string(s));
  const auto [m, params] = search::parse_method_spec(method, "method", seed);
  search::BuildOptions opt;
  opt.threads = threads_or_cores(threads);
  opt.open = [&](std::uint64_t shard) {
    return std::make_unique<io::ByteSink>(search::shard_file(prefix, shard, count));
  };
  opt.history = [](Header& h, const nlohmann::json& entry) {
    ProvenanceEntry e;
    e.program = "vpr.build_shards";
    e.version = kVersion;
    e.time = utc_now();
    e.details = entry;
    h.history.push_back(std::move(e));
  };
  std::vector<std::string> files;
  for (const search::Built& b : search::build_shards(inputs, *m, params, count, shards, opt))
    files.push_back(search::shard_file(prefix, b.shard, count));
  return files;
}

// Ground truth with the name of where it came from (the metrics document records it).
struct PyGroundTruth {
  eval::GroundTruth gt;
  std::string path;
};

struct GtArgs {
  std::string prefix, suffix;
  bool suffix_given = false;
  int views = 5;
  eval::KittiOptions kitti;
  std::string query_names, reference_names;
  bool drop_out_of_range = false;
};

// Every native form vpr-groundtruth reads (its FORM argument), and the TSV ("tsv").
PyGroundTruth ground_truth(const std::string& form, const std::string& path, GtArgs a) {
  PyGroundTruth out{{}, path};
  py::gil_scoped_release release;
  eval::NativeOptions native{{a.prefix, a.suffix}, a.suffix_given, a.views, a.kitti, nullptr};
  eval::IndexNames lists;
  if (form == "pairs" && (!a.query_names.empty() || !a.reference_names.empty())) {
    if (a.query_names.empty() || a.reference_names.empty())
      throw UsageError("index lists need both query_names and reference_names");
    lists.query_list = a.query_names;
    lists.reference_list = a.reference_names;
    lists.drop_out_of_range = a.drop_out_of_range;
    lists.queries = eval::read_index_names(a.query_names);
    lists.references = eval::read_index_names(a.reference_names);
    native.lists = &lists;
  }
  out.gt = eval::read_native(form, path, native);
  return out;
}

// vpr-evaluate's metrics JSON (eval::metrics_document) for rankings given as (name, TSV text) or,
// without text, (path, None): read as the tool reads it.
py::object evaluate(const std::vector<std::pair<std::string, std::optional<std::string>>>& rankings,
                    const PyGroundTruth& gt, const std::vector<std::size_t>& at, const std::string& ap_rule,
                    const std::string& format) {
  if (format != "json" && format != "table") throw UsageError("format must be json or table, not '" + format + "'");
  eval::EvalOptions opt;
  opt.at = at;
  for (auto n : opt.at)
    if (n == 0) throw UsageError("at: N must be at least 1");
  if (ap_rule != "oxford" && ap_rule != "step")
    throw UsageError("ap_rule must be oxford or step, not '" + ap_rule + "'");
  opt.ap_rule = ap_rule;
  nlohmann::json doc;
  std::string table;
  {
    py::gil_scoped_release release;
    std::vector<eval::Evaluation> evals;
    std::vector<std::string> labels;
    for (const auto& [name, text] : rankings) {
      const eval::Ranking rk = text ? eval::parse_ranking(*text, name) : eval::read_ranking(name);
      evals.push_back(eval::evaluate(gt.gt, rk, opt));
      labels.push_back(eval::ranking_label(rk));
    }
    std::vector<std::pair<std::string, const eval::Evaluation*>> named;
    for (std::size_t i = 0; i < evals.size(); ++i) named.emplace_back(labels[i], &evals[i]);
    if (format == "table") {
      table = eval::metrics_table(named);
    } else {
      ProvenanceEntry entry;
      entry.program = "vpr.evaluate";
      entry.version = kVersion;
      entry.time = utc_now();
      doc = eval::metrics_document(gt.gt, gt.path, opt, to_json(entry, Details::kIfAny), named);
    }
  }
  if (format == "table") return py::str(table);
  return to_python(doc);
}

}  // namespace

void bind_search(py::module_& m) {
  py::class_<RankArgs>(m, "_RankArgs")
      .def(py::init([](std::size_t top, std::optional<std::uint32_t> threshold, double ratio, std::string score,
                       unsigned threads, std::string label) {
        return RankArgs{top, threshold, ratio, std::move(score), threads, std::move(label)};
      }));

  py::class_<PyIndex>(m, "_Index")
      .def(py::init<std::string, std::uint64_t>())
      .def_static("load",
                  [](const std::string& path) {
                    py::gil_scoped_release release;
                    return std::make_unique<PyIndex>(search::load_index(path), path);
                  })
      .def("add", &PyIndex::add)
      .def("train", &PyIndex::train)
      .def("query", &PyIndex::query)
      .def("save", &PyIndex::save)
      .def_property_readonly("spec", &PyIndex::spec)
      .def_property_readonly("method", [](const PyIndex& i) { return i.built().method(); })
      .def_property_readonly("params", [](const PyIndex& i) { return to_python(i.built().params()); })
      .def_property_readonly("layout", [](const PyIndex& i) { return to_python(to_json(i.header())); })
      .def_property_readonly("scores", [](const PyIndex& i) { return i.built().scores(); })
      .def_property_readonly("memory_bytes", [](const PyIndex& i) { return i.built().memory_bytes(); })
      .def_property_readonly("stats", [](const PyIndex& i) { return to_python(i.built().stats()); })
      .def_property_readonly("descriptors", [](const PyIndex& i) { return i.built().descriptors(); })
      .def("_image_names", [](const PyIndex& i) {
        std::vector<std::string> names;
        for (const auto& im : i.built().images()) names.push_back(im.name);
        return names;
      });

  m.def("_incremental", &incremental);
  m.def("_build_shards", &build_shards);
  m.def("_ranking_tsv", &ranking_tsv);
  m.def("_read_ranking", [](const std::string& path) {
    eval::Ranking rk;
    {
      py::gil_scoped_release release;
      rk = eval::read_ranking(path);
    }
    return ranking_columns(rk);
  });
  m.def("_parse_ranking", [](const std::string& text, const std::string& name) {
    return ranking_columns(eval::parse_ranking(text, name));
  });

  py::class_<GtArgs>(m, "_GtArgs")
      .def(py::init([](std::string prefix, std::optional<std::string> suffix, int views, std::size_t every,
                       std::size_t min_gap, double max_distance, double max_angle, std::string frame_pattern,
                       std::string query_names, std::string reference_names, bool drop) {
        GtArgs a;
        a.prefix = std::move(prefix);
        a.suffix_given = suffix.has_value();
        a.suffix = suffix.value_or("");
        a.views = views;
        a.kitti.every = every;
        a.kitti.min_gap = min_gap;
        a.kitti.max_distance = max_distance;
        a.kitti.max_angle = max_angle;
        a.kitti.frame_pattern = std::move(frame_pattern);
        a.query_names = std::move(query_names);
        a.reference_names = std::move(reference_names);
        a.drop_out_of_range = drop;
        return a;
      }));
  py::class_<PyGroundTruth>(m, "GroundTruth", "Labelled (query, reference) pairs (formats/ground-truth.md)")
      .def_readonly("path", &PyGroundTruth::path)
      .def_property_readonly("queries", [](const PyGroundTruth& g) { return g.gt.queries(); })
      .def_property_readonly("pairs", [](const PyGroundTruth& g) { return g.gt.pairs(); })
      .def_property_readonly("total_positives", [](const PyGroundTruth& g) { return g.gt.total_positives(); })
      .def("labels",
           [](const PyGroundTruth& g, const std::string& q) {
             std::map<std::string, std::string> out;
             for (const auto& [r, rel] : g.gt.labels(q)) out[r] = eval::relevance_name(rel);
             return out;
           })
      .def("images", [](const PyGroundTruth& g) { return g.gt.images(); })
      .def("to_tsv", [](const PyGroundTruth& g) { return eval::ground_truth_tsv(g.gt); });
  m.def("_ground_truth", &ground_truth);
  m.def("_evaluate", &evaluate);
}

}  // namespace vpr::python

PYBIND11_MODULE(_vpr, m) {
  m.doc() = "vpr-cues: binary descriptors with cues for visual place recognition (docs/python.md)";
  m.attr("__version__") = vpr::kVersion;
  vpr::python::bind_sets(m);
  vpr::python::bind_search(m);
  vpr::python::bind_merge(m);
  vpr::python::bind_verify(m);
}

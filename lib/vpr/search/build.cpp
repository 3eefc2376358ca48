#include <vpr/search/build.hpp>

#include <chrono>
#include <filesystem>
#include <optional>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/search/bow/bow.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/index_file.hpp>

namespace vpr::search {

namespace {

// The stage `name` of `stages`, or no reports.
ProgressFn stage(const StageFn& stages, const std::string& name, const std::string& unit) {
  return stages ? stages(name, unit) : ProgressFn{};
}

}  // namespace

InputSets::InputSets(std::vector<std::string> paths, const std::string& what) : paths_(std::move(paths)) {
  if (paths_.empty()) throw UsageError("no descriptor set to " + what);
  first_ = io::open_reader(paths_.front());
  header_ = first_->header();
}

nlohmann::json InputSets::read(const std::function<void(const Header&, const std::string&)>& check,
                               const std::function<void(const ImageRecord&, const std::string&)>& add,
                               const ProgressFn& progress) {
  std::uint64_t done = 0;
  nlohmann::json names = nlohmann::json::array();
  for (std::size_t i = 0; i < paths_.size(); ++i) {
    auto reader = i == 0 && first_ ? std::move(first_) : io::open_reader(paths_[i]);
    names.push_back(reader->name());
    if (i > 0) check(reader->header(), reader->name());
    ImageRecord record;
    for (std::uint64_t k = 0; reader->next(record); ++k) {
      add(record, reader->name() + ": record " + std::to_string(k));
      ++done;
      if (progress) progress(done, std::nullopt);
    }
  }
  return names;
}

std::pair<std::uint64_t, std::uint64_t> parse_shard(const std::string& text, const std::string& what) {
  const auto slash = text.find('/');
  const auto i = slash == std::string::npos ? std::nullopt : parse_number<std::uint64_t>(text.substr(0, slash));
  const auto n = slash == std::string::npos ? std::nullopt : parse_number<std::uint64_t>(text.substr(slash + 1));
  if (!i || !n || *n == 0 || *n > kMaxShards)
    throw UsageError(what + " '" + text + "' is not I/N with shard count N in 1.." + std::to_string(kMaxShards));
  if (*i >= *n) throw UsageError(what + " " + text + ": shards are numbered 0 to " + std::to_string(*n - 1));
  return {*i, *n};
}

std::string shard_file(const std::string& prefix, std::uint64_t i, std::uint64_t n) {
  return prefix + "-" + std::to_string(i) + "-of-" + std::to_string(n) + ".vpri";
}

std::vector<Built> build_shards(const std::vector<std::string>& inputs, const Method& method,
                                const nlohmann::json& params, std::uint64_t count,
                                const std::vector<std::uint64_t>& selected, const BuildOptions& options) {
  if (count > 1)
    for (const std::string& input : inputs) {
      if (io::is_std_stream(input)) throw UsageError("a sharded index reads its inputs twice: give files, not stdin");
      std::error_code ec;  // a missing file fails when opened, naming it
      if (std::filesystem::exists(input, ec) && !std::filesystem::is_regular_file(input, ec))
        throw UsageError(input + ": a sharded index reads its inputs twice: give regular files, not a pipe or device");
    }
  // The first set's layout is the index's; every further set must have it too.
  InputSets sets(inputs, "index");
  const Header header = sets.header();
  std::vector<std::unique_ptr<Index>> indexes;
  for (std::size_t k = 0; k < selected.size(); ++k) indexes.push_back(method.create(params, header));
  const auto check = [&](const Header& other, const std::string& name) { indexes.front()->check_layout(other, name); };
  UniqueNames names;  // rankings name images, so names are unique across the inputs
  ImageDigest digest;
  ContentDigest content;
  std::uint64_t total = 0;
  nlohmann::json input_names;
  std::vector<double> seconds(selected.size(), 0.0);
  if (count > 1) {
    input_names = sets.read(
        check,
        [&](const ImageRecord& record, const std::string& where) {
          names.add(record.name, where);
          digest.add(record.name);
          content.add(record);
          ++total;
        },
        stage(options.progress, "names", "images"));
  }
  // The database positions of each selected shard; a record goes to the shard whose block holds it.
  std::vector<std::pair<std::uint64_t, std::uint64_t>> blocks;
  for (std::uint64_t s : selected) blocks.push_back(shard_block(s, count, total));
  std::uint64_t position = 0;
  const auto start = std::chrono::steady_clock::now();
  const nlohmann::json read_names = sets.read(
      check,
      [&](const ImageRecord& record, const std::string& where) {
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
      },
      stage(options.progress, "", "images"));
  if (count == 1) input_names = read_names;
  if (position != total && count > 1)
    throw FormatError("the inputs changed while vpr-index read them (" + std::to_string(total) + " images, then " +
                      std::to_string(position) + ")");
  // Each index is written to a temporary file as soon as it is trained; the files are committed
  // together after the last: a failure (a training error, a file that cannot be created, a full disk)
  // leaves none of them (docs/design.md sec. 7).
  std::vector<std::unique_ptr<io::ByteSink>> sinks;
  std::vector<Built> built;
  for (std::size_t k = 0; k < selected.size(); ++k) {
    Index& index = *indexes[k];
    const std::string name = count > 1 ? "training shard " + std::to_string(selected[k]) : "training";
    ProgressFn bar;  // a method that reports no progress (bf, a bow vocabulary file) starts no stage
    const auto t0 = std::chrono::steady_clock::now();
    index.train({options.threads, [&](std::uint64_t done, std::optional<std::uint64_t> all) {
                   if (!bar) bar = stage(options.progress, name, "descriptors");
                   if (bar) bar(done, all);
                 }});
    seconds[k] += seconds_since(t0);
    if (count == 1) seconds[k] = seconds_since(start);
    ShardInfo shard = whole_database(index.images());
    shard.content = content.hex();
    nlohmann::json entry = {{"inputs", input_names},
                            {"method", index.spec()},
                            {"images", index.images().size()},
                            {"descriptors", index.descriptors()}};
    if (count > 1) {
      shard = ShardInfo{selected[k], count, blocks[k].first, total, digest.hex(), content.hex()};
      entry["shard"] = shard.to_json();
    }
    Header h = header;
    if (options.history) options.history(h, entry);
    sinks.push_back(options.open(selected[k]));
    write_index(index, h, seconds[k], *sinks.back(), shard);
    sinks.back()->finish();  // closed until the commit: thousands of shards hold no descriptors
    built.push_back({selected[k], index.images().size(), index.descriptors(), index.memory_bytes(), seconds[k],
                     index.spec(), header.layout_string()});
  }
  io::ByteSink::commit_together(sinks);  // a signal comes before the first rename or after the last
  return built;
}

bool vocabulary_text(const std::string& output) {
  return output.size() > 4 && output.compare(output.size() - 4, 4, ".txt") == 0;
}

TrainedVocabulary train_vocabulary(const std::vector<std::string>& inputs, const nlohmann::json& params,
                                   const std::string& output, unsigned threads, const StageFn& progress) {
  InputSets sets(inputs, "train on");
  const Header& header = sets.header();
  const Metric metric(header);
  BitMatrix rows(metric.row_words() * 64);
  std::vector<std::uint64_t> offsets{0};
  const auto start = std::chrono::steady_clock::now();
  sets.read(
      [&](const Header& other, const std::string& name) {
        if (!header.same_layout(other))
          throw FormatError(name + ": descriptor layout " + other.layout_string() + " differs from " +
                            header.layout_string());
      },
      [&](const ImageRecord& record, const std::string&) {
        metric.append(record, rows);
        offsets.push_back(rows.rows());
      },
      stage(progress, "", "images"));
  const bow::Vocabulary voc =
      bow::Vocabulary::train(metric, header.layout_string(), rows.data(), rows.rows(), offsets,
                             bow::train_options(params, threads, stage(progress, "vocabulary", "descriptors")));
  if (vocabulary_text(output)) {
    std::ostringstream out;
    voc.write_text(out, metric);
    io::ByteSink sink(output);
    sink.write(out.str());
    sink.commit();
  } else {
    voc.save(output);
  }
  return {voc.words(), voc.nodes(),  offsets.size() - 1,   rows.rows(),
          voc.k(),     voc.levels(), seconds_since(start), header.layout_string()};
}

}  // namespace vpr::search

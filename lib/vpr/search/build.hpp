// Building indexes from descriptor sets, as vpr-index does (docs/vpr-index.md): the input sets read
// in order with their layout checked, the sharded build of formats/index.md sec. 2.1 with its
// all-or-nothing commit, and a bow vocabulary trained on the inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/progress.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/io/descriptor_io.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::search {

// How a build reports progress: `stage(name, unit)` starts a stage ("names", "images"; "", then
// "training", "training shard 3", "vocabulary") and returns its callback; a stage ends when the next
// one starts or the build returns. A training that reports nothing (bf, a bow vocabulary file)
// starts no stage. Empty: no reports.
using StageFn = std::function<ProgressFn(const std::string& name, const std::string& unit)>;

// The input descriptor sets, read in order: the first set's header is the layout; `check(header,
// name)` sees each further set's header before its records, `add(record, where)` every record with
// its place ("FILE: record K"). A second read() opens the inputs again (not for stdin).
class InputSets {
 public:
  // UsageError "no descriptor set to <what>" for no paths; opens the first.
  InputSets(std::vector<std::string> paths, const std::string& what);
  const Header& header() const { return header_; }
  // Reads every record, reporting images read to `progress`; returns the names of the sets.
  nlohmann::json read(const std::function<void(const Header&, const std::string&)>& check,
                      const std::function<void(const ImageRecord&, const std::string&)>& add,
                      const ProgressFn& progress = {});

 private:
  std::vector<std::string> paths_;
  std::unique_ptr<io::DescriptorReader> first_;
  Header header_;
};

// "I/N" (--shard): two unsigned integers, N in 1..kMaxShards, I < N; UsageError naming `what`.
std::pair<std::uint64_t, std::uint64_t> parse_shard(const std::string& text, const std::string& what = "--shard");
// The file of shard `i` of `n` for the prefix `prefix`: PREFIX-I-of-N.vpri.
std::string shard_file(const std::string& prefix, std::uint64_t i, std::uint64_t n);

struct BuildOptions {
  unsigned threads = 1;
  StageFn progress;
  // The output of shard `shard` (count 1: shard 0, the whole database); required.
  std::function<std::unique_ptr<io::ByteSink>(std::uint64_t shard)> open;
  // Adds this run's provenance to the header an index file stores; `entry` holds inputs, method,
  // images, descriptors and, sharded, shard. Empty: the header is stored as the inputs give it.
  std::function<void(Header& header, const nlohmann::json& entry)> history;
};

// One index built and written.
struct Built {
  std::uint64_t shard = 0;
  std::size_t images = 0;
  std::uint64_t descriptors = 0, memory_bytes = 0;
  double seconds = 0;        // adding and training (count 1: reading too)
  std::string spec, layout;  // Index::spec(), Header::layout_string()
};

// Builds the indexes of the `selected` shards of `count` over `inputs` (the spec's method and
// complete parameters, parse_method_spec) and writes each to options.open(shard); count 1, selected
// {0}: the whole database. Sharded, the inputs are read twice: first every name (the image count and
// digest that define the blocks), then the records of the selected blocks; they must be regular
// files (UsageError). Each index is written as soon as it is trained and the outputs are committed
// together after the last (io::ByteSink::commit_together): a failure leaves none of them. Image names
// must be unique across the inputs (FormatError).
std::vector<Built> build_shards(const std::vector<std::string>& inputs, const Method& method,
                                const nlohmann::json& params, std::uint64_t count,
                                const std::vector<std::uint64_t>& selected, const BuildOptions& options);

// A vocabulary trained on every descriptor of the inputs (one image per record) with bow parameters
// `params`, written to `output` (formats/vocabulary.md; a name ending in .txt: ORB-SLAM's text format).
struct TrainedVocabulary {
  std::size_t words = 0, nodes = 0, images = 0, descriptors = 0;
  std::uint32_t k = 0, levels = 0;
  double seconds = 0;
  std::string layout;
};
bool vocabulary_text(const std::string& output);  // the .txt rule above
TrainedVocabulary train_vocabulary(const std::vector<std::string>& inputs, const nlohmann::json& params,
                                   const std::string& output, unsigned threads, const StageFn& progress = {});

}  // namespace vpr::search

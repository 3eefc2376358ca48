// The one interface of every search method (docs/design.md sec. 5): images are added, the index is trained,
// queried with the descriptors of a query image, saved and loaded (formats/index.md). Methods are
// created by spec strings through the registry (<vpr/search/registry.hpp>).
#pragma once

#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/bits.hpp>
#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/progress.hpp>
#include <vpr/search/metric.hpp>

namespace vpr::search {

class PayloadWriter;
class PayloadReader;

// One database image, in the order the images were added (its position is its id in the index).
struct ImageInfo {
  std::uint64_t id = 0;  // the record's id in its descriptor set
  std::string name;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::uint32_t descriptors = 0;
  friend bool operator==(const ImageInfo&, const ImageInfo&) = default;
};

struct QueryOptions {
  std::uint32_t threshold = 0;  // a descriptor pair matches when its distance is <= threshold
  std::string score;            // one of Index::scores(); empty = the method's default
  // Only database images at positions < limit are scored (the incremental protocol's minimum gap).
  std::size_t limit = std::numeric_limits<std::size_t>::max();
  unsigned threads = 1;  // worker threads a method may use inside one query
};

// What Index::train may use besides the index: the caller's worker threads and a progress callback
// (done, total, in the method's own unit: bow counts descriptors clustered into its vocabulary). The
// same for every method, so that callers (vpr-index) train any index alike.
struct TrainContext {
  unsigned threads = 1;
  ProgressFn progress;  // may be empty
};

// The score of one database image for one query (higher is better).
struct Hit {
  std::uint32_t image = 0;  // position in Index::images()
  double score = 0;
  std::uint32_t matches = 0;  // descriptor matches behind the score
  friend bool operator==(const Hit&, const Hit&) = default;
};

class Index {
 public:
  virtual ~Index() = default;
  Index(const Index&) = delete;
  Index& operator=(const Index&) = delete;

  // Registry name ("bf", "hbst") and every parameter with its defaults resolved.
  const std::string& method() const { return method_; }
  virtual nlohmann::json params() const = 0;
  // Canonical spec string: name, then the parameters in key order ("hbst:delta=0.1,leaf=50").
  std::string spec() const;

  // The descriptor layout the index was built for (a descriptor-set header without history).
  const Header& layout() const { return layout_; }
  const Metric& metric() const { return metric_; }
  const std::vector<ImageInfo>& images() const { return images_; }
  std::uint64_t descriptors() const { return descriptors_; }

  // Throws FormatError naming both layouts if descriptors of `other` cannot be searched here.
  // `what` names the other side (a file).
  void check_layout(const Header& other, const std::string& what) const;

  // Adds one image; returns its position. The record must have the index's layout (validated
  // by the reader). The method may defer work to train().
  std::uint32_t add(const ImageRecord& record);
  // Makes every added image searchable as the method intends (HBST splits leaves, BoW builds its
  // vocabulary...). Cheap when there is nothing to do. A method may use context's threads and
  // report progress; train() is train({}): one thread, no progress.
  virtual void train(const TrainContext& context) { (void)context; }
  void train() { train(TrainContext{}); }

  // The score of every database image (positions < options.limit) that scored above 0, in any
  // order. Safe to call from several threads at once on an index that is not being modified.
  virtual std::vector<Hit> query(const ImageRecord& query, const QueryOptions& options) const = 0;
  // The image scores the method offers, as its registry entry lists them; the first is the default.
  const std::vector<std::string>& scores() const;
  // Throws UsageError if `score` is neither empty nor one of scores(); returns the score to use.
  std::string resolve_score(const std::string& score) const;

  // Bytes the index holds in memory (payload structures, not counting the image table).
  virtual std::uint64_t memory_bytes() const = 0;
  // Method-specific facts for vpr-inspect (HBST: depth, leaves, leaf sizes).
  virtual nlohmann::json stats() const { return nlohmann::json::object(); }

  // The method payload (formats/index.md sec. 4).
  virtual void save_payload(PayloadWriter& out) const = 0;
  virtual void load_payload(PayloadReader& in) = 0;

  // Restores the image table of a loaded index (formats/index.md sec. 3), before load_payload().
  void restore_images(std::vector<ImageInfo> images);

 protected:
  Index(std::string method, const Header& layout);
  // Stores the packed rows (Metric layout) of the image just appended to images().
  virtual void add_rows(std::uint32_t image, const BitMatrix& rows) = 0;

 private:
  std::string method_;
  Header layout_;
  Metric metric_;
  std::vector<ImageInfo> images_;
  std::uint64_t descriptors_ = 0;
};

// Sorts hits best first: score descending, ties by image position; keeps the first `top` (0 = all).
void rank_hits(std::vector<Hit>& hits, std::size_t top);

// The match threshold for `--threshold-ratio R` on descriptors of `bits` augmented bits: the paper's
// benchmark code matches when distance < floor(R * bits), so the threshold (distance <= T) is
// floor(R * bits) - 1, and at least 0. Throws UsageError for R outside [0, 1].
std::uint32_t threshold_from_ratio(double ratio, std::uint64_t bits);

}  // namespace vpr::search

// The augmenter (formats/cues.md sec. 4 and 6): transforms a descriptor set's header (adds cue
// layout entries, widens the descriptors or the cue bits, adds cue value channels) and each of its
// records (writes the cue strings of every keypoint), and streams a whole set record by record.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/progress.hpp>
#include <vpr/cues/cue_spec.hpp>
#include <vpr/image/limits.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace vpr::cues {

// A requested cue conflicts with the input set: its name is taken, its value channel exists, the
// values it should take from the input are missing, or the result would be too wide.
class LayoutError : public Error {
 public:
  using Error::Error;
};

// What to do with a value outside its cue's range (a keypoint outside the image, a label >= N, a
// depth or column value outside [min, max)).
enum class OutOfRange { error, clamp };
std::string to_string(OutOfRange policy);                                         // "error", "clamp"
OutOfRange parse_out_of_range(const std::string& text, const std::string& what);  // UsageError

// The widest descriptor or cue-bit string a set may have (formats/descriptor-set.md sec. 1).
inline constexpr std::uint64_t kMaxBits = std::uint64_t{1} << 20;

struct AugmentOptions {
  std::vector<CueSpec> cues;
  std::uint32_t weight = 1;  // for cues without weight=
  Mode mode = Mode::append;  // for cues without mode=
  OutOfRange out_of_range = OutOfRange::error;
  image::Limits limits;  // for label and depth maps
};

struct AugmentStats {
  std::uint64_t images = 0;
  std::uint64_t keypoints = 0;
  // Per added cue: how many values were clamped (keypoints; images for column cues).
  std::vector<std::uint64_t> clamped;
  void add(const AugmentStats& other);
};

class Augmenter {
 public:
  // Builds the output header from `input`. Throws UsageError if no cue is given or one name is
  // given twice, LayoutError for a conflict with the input (see above), and IoError / FormatError
  // (naming the file) if a column table cannot be read. `input_name` names the input set in
  // messages about its header (e.g. a cue that is already in it).
  Augmenter(const Header& input, AugmentOptions options, const std::string& input_name = "the input set");
  ~Augmenter();
  Augmenter(const Augmenter&) = delete;
  Augmenter& operator=(const Augmenter&) = delete;

  const Header& input_header() const { return in_; }
  // The output header: the input's, with the added cues (history unchanged).
  const Header& header() const { return out_; }
  // The layout entries added, in the order of the specs.
  std::size_t added() const { return cues_.size(); }
  const CueLayout& layout(std::size_t k) const;
  // "keypoints", or "images" for column cues (the unit of AugmentStats::clamped).
  const char* clamp_unit(std::size_t k) const;

  // Transforms one record of the input set into the output set. Thread-safe. `context` prefixes
  // error messages (e.g. "db.vprs: record 3"); errors name the image and the keypoint: FormatError
  // for values out of range (unless clamping), wrongly sized or unusable maps and missing table
  // rows, IoError for maps that cannot be opened.
  ImageRecord apply(ImageRecord record, const std::string& context, AugmentStats& stats) const;

 private:
  struct Cue;
  Header in_, out_;
  AugmentOptions opt_;
  std::vector<std::unique_ptr<Cue>> cues_;
  std::size_t scratch_words_ = 1;
};

// Reads every record of `reader`, augments it and writes it to `writer` in input order (the caller
// calls writer.finish()). Memory is constant in the number of records: with threads > 1, records
// are read and augmented by worker threads (reading in input order) while this thread writes, with
// a bounded number in flight (vpr::parallel_ordered). progress(done, total) after each record.
AugmentStats augment_stream(io::DescriptorReader& reader, io::DescriptorWriter& writer, const Augmenter& augmenter,
                            unsigned threads, const ProgressFn& progress = {});

}  // namespace vpr::cues

// The ground-truth model (formats/ground-truth.md) and readers for the datasets' native forms.
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace vpr::eval {

enum class Relevance { kGood, kOk, kJunk };

const char* relevance_name(Relevance r);

// Queries in order of first appearance; for each, the labelled references. A query may have none
// (it is still evaluated: its AP is undefined and it is reported).
class GroundTruth {
 public:
  // Declares a query (no-op if known).
  void add_query(const std::string& query);
  // Labels (query, reference); a pair given twice keeps the strongest label (good > ok > junk).
  void add(const std::string& query, const std::string& reference, Relevance r);

  const std::vector<std::string>& queries() const { return queries_; }
  bool has_query(const std::string& q) const { return labels_.count(q) != 0; }
  // The labels of a query (empty map for an unknown query).
  const std::map<std::string, Relevance>& labels(const std::string& q) const;
  // nullptr when (q, r) is unlabelled (a negative).
  const Relevance* label(const std::string& q, const std::string& r) const;
  std::size_t positives(const std::string& q) const;  // good + ok
  std::size_t total_positives() const;
  std::size_t pairs() const;
  // True if the name is a query or a labelled reference of any query.
  bool names(const std::string& image) const;
  // Every image named (queries and references), sorted.
  std::vector<std::string> images() const;

 private:
  std::vector<std::string> queries_;
  std::map<std::string, std::map<std::string, Relevance>> labels_;
  std::map<std::string, std::size_t> referenced_;
};

// Every reader below takes "-" for stdin (named "stdin" in messages), except read_oxford's folder;
// a file that cannot be read is an IoError naming it.

// formats/ground-truth.md sec. 2: the TSV. Throws FormatError("file: line N: ...").
GroundTruth read_ground_truth_tsv(const std::string& path);
std::string ground_truth_tsv(const GroundTruth& gt);
// One name per line, as vpr-extract's --list reads them (vpr-groundtruth --list-out, --queries-out).
std::string name_lines(const std::vector<std::string>& names);

// How native names become image names: prefix + name + suffix.
struct NameStyle {
  std::string prefix;
  std::string suffix;
};

// `query relevant...` per line (tests/data/corridor/gt.txt; VPR-Bench lists hold indices, see
// read_index_pairs); `#` comments. Names are taken as written (with the style around them).
GroundTruth read_pairs(const std::string& path, const NameStyle& style = {});
// The image names of a list, by index: entry k (0-based) is the name of index k. `path` is an
// image list as vpr-extract reads it ("-" = stdin; one image per line, kept as written; '#' starts
// a comment; blank lines are skipped; surrounding white space is trimmed), or a folder: its regular
// files not starting with '.', sorted by name (byte order), each named folder/file (VPR-Bench's
// packaged query/ and ref/ folders are indexed so).
std::vector<std::string> read_index_names(const std::string& path);

struct IndexNames {
  std::string query_list, reference_list;        // where the names came from, for messages
  std::vector<std::string> queries, references;  // index -> image name
  bool drop_out_of_range = false;                // drop indices outside the lists instead of failing
};
struct IndexStats {
  std::size_t dropped_queries = 0;     // lines whose query index was outside the list
  std::size_t dropped_references = 0;  // reference indices outside the list
};
// `query_index relevant_index...` per line (VPR-Bench's ground_truth_new.npy as text); `#` comments.
// Indices are 0-based into lists.queries and lists.references. An index that is not a number, is
// outside its list (unless drop_out_of_range) or a query given twice: FormatError("file: line N: ...").
GroundTruth read_index_pairs(const std::string& path, const IndexNames& lists, IndexStats* stats = nullptr);
// `image group` per line (UKBench): every image is a query, the others of its group are good.
GroundTruth read_groups(const std::string& path, const NameStyle& style = {});
// An Oxford/Paris gt_files folder: *_query.txt ("oxc1_NAME x1 y1 x2 y2"), *_good/_ok/_junk.txt.
// Queries are named by their image (query files in sorted order). With `paris`, every image
// lives in its landmark folder: paris_<landmark>_NNNNNN -> <landmark>/paris_<landmark>_NNNNNN.
GroundTruth read_oxford(const std::string& folder, bool paris, const NameStyle& style);
// INRIA Holidays perfect_result.dat: `q.jpg 0 r1.jpg 1 r2.jpg ...`; the query itself is not a positive.
GroundTruth read_holidays(const std::string& path, const NameStyle& style = {});
// ZuBuD mapping: `qimg####.JPG object####[.view##.png]` per line (a `Query ...` header is skipped);
// the object's `views` views object####.view01.png ... are good.
GroundTruth read_zubud(const std::string& path, int views, const NameStyle& style = {});

struct KittiOptions {
  std::size_t every = 10;                  // every N-th frame is processed
  std::size_t min_gap = 500;               // pairs closer than this many frames are not evaluated
  double max_distance = 10.0;              // metres between camera centres
  double max_angle = 0.314;                // radians of relative rotation
  std::string frame_pattern = "%06d.png";  // printf pattern of a frame's name, given its index
};
// A KITTI poses file (12 numbers, a row-major 3x4 camera-to-world matrix, per line). Every
// processed frame is a query against the earlier processed frames at least min_gap frames before it.
GroundTruth read_kitti_poses(const std::string& path, const KittiOptions& options);
// The frame name for index i under a printf pattern with one integer conversion.
std::string frame_name(const std::string& pattern, std::size_t i);

// The native forms vpr-groundtruth reads (its FORM argument, docs/vpr-groundtruth.md), in one place
// for the tool and the Python module.
inline constexpr const char* kNativeForms[] = {"oxford", "paris", "holidays",   "zubud",
                                               "groups", "pairs", "kitti-poses"};
struct NativeOptions {
  NameStyle style;  // oxford and paris: suffix ".jpg" unless suffix_given
  bool suffix_given = false;
  int views = 5;                      // zubud
  KittiOptions kitti;                 // kitti-poses; its frame_pattern goes between the style's prefix and suffix
  const IndexNames* lists = nullptr;  // pairs with indices (read_index_pairs) instead of names
};
// Reads `path` in native form `form` (one of kNativeForms, or "tsv" for the TSV itself) with the
// reader above that reads it; UsageError for another form.
GroundTruth read_native(const std::string& form, const std::string& path, const NativeOptions& options,
                        IndexStats* stats = nullptr);

}  // namespace vpr::eval

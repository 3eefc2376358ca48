// A loop sequence of real images for the benchmarks: places are the repository's real
// photographs (tests/data), a visit to a place is a few consecutive frames, each a random homography
// of the place's photograph (zoom, rotation, shift, corner jitter, with a small drift from frame to
// frame inside the visit) plus gain, bias, Gaussian noise and blur; a place is revisited only after a
// gap. The frames are 8-bit grey images; described with ORB (1000 keypoints) they are the KITTI-scale
// data of bench_bow, bench_bf, bench_hbst and bench_lsh, and the loop_sequence program writes them,
// their image list and their ground truth (formats/ground-truth.md) so that the real tools run on them.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/eval/ground_truth.hpp>
#include <vpr/search/index.hpp>

#include "bench_data.hpp"

namespace vpr::bench {

struct LoopOptions {
  std::size_t frames = 454;
  int width = 640, height = 480;
  std::size_t min_visit = 3, max_visit = 6;  // frames per visit
  std::size_t revisit_gap = 50;              // frames between the end of a visit and a revisit, at least
  double revisit_share = 0.5;                // chance that a visit returns to a place (when one is old enough)
  std::uint32_t keypoints = 1000;            // ORB keypoints every frame must have: a frame with fewer is
                                             // drawn again (0: no check)
  std::uint64_t seed = 1;
};

// Per frame: its place (an index into the photographs) and the object the photograph shows.
struct LoopTruth {
  std::vector<std::size_t> place, object;
};

struct LoopSequence {
  std::vector<cv::Mat> frames;            // CV_8UC1, width x height
  std::vector<std::string> names;         // "frames/000000.png", ... (the image names of the list)
  LoopTruth truth;                        // per frame
  std::vector<std::size_t> visit;         // per frame: the visit it belongs to (0, 1, ...)
  std::vector<std::string> photos;        // the place photographs (paths under tests/data)
  std::vector<std::size_t> group;         // per photo: the object it shows (place_photos)
  std::vector<vpr::ImageRecord> records;  // with options.keypoints: the frames described (ORB)
  vpr::Header header;                     // their header
  std::uint32_t keypoints = 0;            // the records' max_features (0: no records)
  std::size_t redrawn = 0;                // frames drawn again for too few keypoints
};

// The photographs the places are made of: the textured ones (see the .cpp) among the UKBench images
// (4 views of each object: views of one object are different places, but a pair of them is neither
// a loop nor a false one: junk) and the graffiti wall. groups[i], if asked for, is photo i's object.
std::vector<std::string> place_photos(std::vector<std::size_t>* groups = nullptr);

// Deterministic for options.seed.
LoopSequence make_loop_sequence(const LoopOptions& options = {});

// Frames p < f of the incremental protocol with minimum gap T: a loop (the same place, at least T
// positions apart), junk (different views of the same object, at least T apart: neither a loop nor
// a false one) or a negative (everything else, and every pair closer than T).
enum class LoopLabel { negative, loop, junk };
LoopLabel loop_label(const LoopTruth& truth, std::size_t f, std::size_t p, std::size_t min_gap);

// The ground truth of that protocol: every frame is a query (in order); its references are the
// earlier frames labelled loop (good) or junk.
vpr::eval::GroundTruth loop_ground_truth(const LoopSequence& seq, std::size_t min_gap);

// The frames described with ORB (at most max_features keypoints each, named as seq.names; the records
// of make_loop_sequence if it made them for max_features): the benchmarks' Sequence (bench_data.hpp;
// source = the frame's place) and the truth.
struct LoopData {
  Sequence sequence;
  LoopTruth truth;
};
LoopData describe_loop_sequence(const LoopSequence& seq, std::uint32_t max_features = 1000);
// make_loop_sequence(options) described: the loop sequence of the benchmarks.
LoopData loop_scale_sequence(const LoopOptions& options = {});

// Quality of an incremental run: every hit of frame f's query (scoring only images <= f - T) is a
// pair; junk pairs are left out; the global PR curve over the score (eval::pr_by_score).
struct LoopQuality {
  double max_f1 = 0, recall_at_full_precision = 0;
  std::size_t loop_pairs = 0;  // positives
};
// hits[f] are frame f's hits (image positions in sequence order).
LoopQuality loop_quality(const LoopTruth& truth, std::size_t min_gap,
                         const std::vector<std::vector<vpr::search::Hit>>& hits);

// The incremental protocol on the described frames with min gap T (query limited to images at least
// T positions earlier, add, train): per-frame hits and the times of each step (bench_data.hpp).
struct IncrementalRun {
  std::vector<std::vector<vpr::search::Hit>> hits;
  double query_s = 0, add_s = 0, train_s = 0;
  double ms_per_frame() const;
};
IncrementalRun run_incremental(vpr::search::Index& index, const std::vector<vpr::ImageRecord>& frames,
                               const vpr::search::QueryOptions& options, std::size_t min_gap);

// The data of bench_bf, bench_hbst and bench_lsh: with `loop` the loop sequence of real warped images
// (the default options but `frames`; 1000 ORB each), else the jittered-copy KITTI-scale sequence
// (bench_data.hpp: `frames` x `per_image`, truth empty). describe_sequence(): one line naming it.
LoopData benchmark_sequence(bool loop, std::size_t frames, std::size_t per_image = 1000);
const char* describe_sequence(bool loop);

// The minimum gap of the loop pairs of every benchmark on the loop sequence (bench_bow's T = 24).
constexpr std::size_t kLoopGap = 24;
// --loop of bench_bf, bench_hbst and bench_lsh: the incremental protocol with minimum gap `min_gap`
// on a fresh index of `spec` (`options` but the limit), its quality over the loop pairs, and the
// line "  loop pairs (...): max F1 ..., recall at 100% precision ..., ms/frame" printed.
LoopQuality report_loop_quality(const std::string& spec, const LoopData& data, const vpr::search::QueryOptions& options,
                                std::size_t min_gap = kLoopGap);

// A command-line count of loop_sequence and bench_bow (core/number.hpp parse_number): the value, or
// a message naming `program` and exit status 2.
std::uint64_t count_argument(const char* program, const char* text);

}  // namespace vpr::bench

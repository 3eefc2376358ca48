// loop_sequence: writes the loop sequence of loop_sequence.hpp so that the real tools run on it:
//   OUT/frames/000000.png ...  the frames (640 x 480 grey PNG by default)
//   OUT/images.txt             the image list (vpr-extract --list), names relative to OUT
//   OUT/gt.tsv                 the ground truth for --min-gap T (formats/ground-truth.md)
// With --stats it also describes the frames (ORB, 1000 keypoints) and prints the keypoint counts.
// usage: loop_sequence OUT [--frames N] [--seed S] [--min-gap T] [--stats]
#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include <vpr/eval/ground_truth.hpp>

#include "loop_sequence.hpp"

int main(int argc, char** argv) {
  vpr::bench::LoopOptions o;
  std::size_t min_gap = 24;
  std::string out;
  bool stats = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) {
      o.frames = vpr::bench::count_argument("loop_sequence", argv[++i]);
    } else if (a == "--seed" && i + 1 < argc) {
      o.seed = vpr::bench::count_argument("loop_sequence", argv[++i]);
    } else if (a == "--min-gap" && i + 1 < argc) {
      min_gap = vpr::bench::count_argument("loop_sequence", argv[++i]);
    } else if (a == "--stats") {
      stats = true;
    } else if (out.empty() && !a.empty() && a[0] != '-') {
      out = a;
    } else {
      out.clear();
      break;
    }
  }
  if (out.empty() || o.frames == 0) {
    std::fprintf(stderr, "usage: loop_sequence OUT [--frames N] [--seed S] [--min-gap T] [--stats]\n");
    return 2;
  }
  try {
    const vpr::bench::LoopSequence seq = vpr::bench::make_loop_sequence(o);
    const std::filesystem::path dir(out);
    std::filesystem::create_directories(dir / "frames");
    std::ofstream list(dir / "images.txt");
    for (std::size_t f = 0; f < seq.frames.size(); ++f) {
      if (!cv::imwrite((dir / seq.names[f]).string(), seq.frames[f]))
        throw std::runtime_error("cannot write " + seq.names[f]);
      list << seq.names[f] << '\n';
    }
    std::ofstream gt(dir / "gt.tsv");
    const vpr::eval::GroundTruth truth = vpr::bench::loop_ground_truth(seq, min_gap);
    gt << vpr::eval::ground_truth_tsv(truth);
    if (!list || !gt) throw std::runtime_error("cannot write the list or the ground truth");
    std::printf("%zu frames, %zu visits, %zu places, %zu loop pairs (min gap %zu) in %s\n", seq.frames.size(),
                seq.visit.back() + 1, seq.photos.size(), truth.total_positives(), min_gap, out.c_str());
    if (stats) {
      const vpr::bench::LoopData data = vpr::bench::describe_loop_sequence(seq);
      std::size_t lo = SIZE_MAX, hi = 0, sum = 0, full = 0;
      for (const auto& im : data.sequence.images) {
        lo = std::min(lo, im.size());
        hi = std::max(hi, im.size());
        sum += im.size();
        if (im.size() == 1000) ++full;
      }
      std::vector<std::size_t> least(seq.photos.size(), SIZE_MAX);
      for (std::size_t f = 0; f < seq.frames.size(); ++f)
        least[seq.truth.place[f]] = std::min(least[seq.truth.place[f]], data.sequence.images[f].size());
      for (std::size_t p = 0; p < least.size(); ++p)
        if (least[p] < 1000 && least[p] != SIZE_MAX) std::printf("  %s: %zu\n", seq.photos[p].c_str(), least[p]);
      std::printf("%zu frames drawn again for too few keypoints\n", seq.redrawn);
      std::printf("ORB keypoints per frame: min %zu, mean %.1f, max %zu; %zu of %zu frames have 1000\n", lo,
                  static_cast<double>(sum) / static_cast<double>(data.sequence.images.size()), hi, full,
                  data.sequence.images.size());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "loop_sequence: %s\n", e.what());
    return 1;
  }
  return 0;
}

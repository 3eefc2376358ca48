// bench_descriptors: descriptor matching precision under known geometry (tests/support/matching_eval.hpp),
// every descriptor x every transformation, printed as Markdown tables (docs/descriptors.md).
//
// Images: the 16 held-out ukbench images 40..55 (not in FREAK's training set), each against its own
// synthetic warps (rotation about the centre 15/30/45 degrees, scale 0.7/1.4, Gaussian blur sigma 2,
// brightness +40, gain 0.7, and the identity as a sanity check), plus the real pair graf1 -> graf3
// with its ground-truth homography. Per cell the counts are pooled over the images: precision =
// correct nearest-neighbour matches / first-image keypoints whose projection is inside the second
// image, tolerance 3 px.
//
// Tables: precision; the random-bits baseline (same keypoints, random strings of the same width);
// the detector's repeatability (share of counted keypoints with any second-image keypoint within
// 3 px, the ceiling of precision); precision / repeatability (the descriptor's part); precision /
// random baseline; counted keypoints per pair.
//
// Options: --max-features N (default 1000), --descriptors DESC[@DETECTOR],... (default all five with
// their own detectors, then brief@orb and freak@orb), --images 40-55 (ukbench indices, ranges and
// commas), --data DIR (default the source tree's tests/data),
// --threads T (images in parallel, default 1; OpenCV's own threads are set to 1).
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <vpr/core/hamming.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/features/warp.hpp>

#include "matching_eval.hpp"

namespace {

using vpr::test::MatchingResult;

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "bench_descriptors: %s\n", message.c_str());
  std::exit(2);
}

struct Options {
  std::uint32_t max_features = 1000;
  // DESCRIPTOR[@DETECTOR]: the last two rows put BRIEF and FREAK on ORB's keypoints (multi-scale,
  // with sizes), which separates the descriptor from the FAST detector.
  std::vector<std::string> descriptors = {"orb", "brisk", "akaze", "brief", "freak", "brief@orb", "freak@orb"};
  std::vector<int> images;  // ukbench indices; default 40..55
  std::string data = std::string(VPR_SOURCE_DIR) + "/tests/data";
  unsigned threads = 1;
};

long parse_int(const std::string& s, const char* option) {
  char* end = nullptr;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (s.empty() || *end != '\0') fail(std::string("bad value for ") + option + ": '" + s + "'");
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) fail("missing value for " + a);
      return argv[++i];
    };
    if (a == "--max-features") {
      const long v = parse_int(value(), "--max-features");
      if (v < 1) fail("--max-features must be at least 1");
      o.max_features = static_cast<std::uint32_t>(v);
    } else if (a == "--descriptors") {
      o.descriptors.clear();
      std::stringstream in(value());
      for (std::string d; std::getline(in, d, ',');)
        if (!d.empty()) o.descriptors.push_back(d);
      if (o.descriptors.empty()) fail("--descriptors: empty list");
    } else if (a == "--images") {
      o.images.clear();
      std::stringstream in(value());
      for (std::string item; std::getline(in, item, ',');) {
        const auto dash = item.find('-');
        const long lo = parse_int(item.substr(0, dash), "--images");
        const long hi = dash == std::string::npos ? lo : parse_int(item.substr(dash + 1), "--images");
        if (lo < 0 || hi > 55 || lo > hi) fail("--images: '" + item + "' is not in 0..55");
        for (long k = lo; k <= hi; ++k) o.images.push_back(static_cast<int>(k));
      }
      if (o.images.empty()) fail("--images: empty list");
    } else if (a == "--data") {
      o.data = value();
    } else if (a == "--threads") {
      const long v = parse_int(value(), "--threads");
      if (v < 1) fail("--threads must be at least 1");
      o.threads = static_cast<unsigned>(v);
    } else if (a == "-h" || a == "--help") {
      std::printf(
          "usage: bench_descriptors [--max-features N] [--descriptors DESC[@DETECTOR],...]\n"
          "                         [--images 40-55] [--data DIR] [--threads T]\n");
      std::exit(0);
    } else {
      fail("unknown option '" + a + "'");
    }
  }
  if (o.images.empty())
    for (int k = 40; k <= 55; ++k) o.images.push_back(k);
  return o;
}

std::string fmt(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options opt = parse(argc, argv);
    vpr::features::set_opencv_threads(1);
    const auto start = std::chrono::steady_clock::now();

    std::vector<cv::Mat> images;
    std::string image_list;
    for (const int i : opt.images) {
      images.push_back(vpr::test::ukbench_image(opt.data, i));
      if (!image_list.empty()) image_list += ',';
      image_list += std::to_string(i);
    }
    const auto transformations = vpr::test::standard_transformations(images.front().size());
    for (const auto& im : images)
      if (im.size() != images.front().size()) fail("the ukbench images differ in size");
    const vpr::test::ImagePair graf = vpr::test::graf_pair(opt.data + "/opencv_graf_homography");

    std::vector<std::string> columns;
    for (const auto& t : transformations) columns.push_back(t.name);
    columns.push_back("graf1->3");

    // results[descriptor][column], pooled over the images.
    std::map<std::string, std::map<std::string, MatchingResult>> results;
    std::map<std::string, std::string> labels;
    for (const auto& name : opt.descriptors) {
      vpr::features::ExtractorOptions eo;
      const auto at = name.find('@');
      eo.descriptor = name.substr(0, at);
      if (at != std::string::npos) eo.detector = name.substr(at + 1);
      eo.max_features = opt.max_features;
      const vpr::features::Extractor extractor(eo);
      labels[name] = extractor.type() + "-" + std::to_string(extractor.bits()) +
                     (at == std::string::npos ? "" : " on " + extractor.detector() + " keypoints");
      std::mutex mutex;
      std::atomic<std::size_t> next{0};
      std::exception_ptr error;
      auto work = [&] {
        try {
          for (std::size_t k = next++; k < images.size(); k = next++) {
            const vpr::ImageRecord original = extractor.extract(images[k]);
            std::vector<MatchingResult> row;
            for (const auto& t : transformations) {
              const cv::Mat second = vpr::features::warp_image(images[k], t);
              row.push_back(vpr::test::evaluate_records(original, extractor.extract(second), t.H, second.size()));
            }
            std::lock_guard lock(mutex);
            for (std::size_t c = 0; c < transformations.size(); ++c) results[name][transformations[c].name] += row[c];
          }
        } catch (...) {
          std::lock_guard lock(mutex);
          if (!error) error = std::current_exception();
        }
      };
      std::vector<std::thread> pool;
      for (unsigned t = 1; t < opt.threads; ++t) pool.emplace_back(work);
      work();
      for (auto& th : pool) th.join();
      if (error) std::rethrow_exception(error);
      results[name]["graf1->3"] = vpr::test::evaluate_pair(extractor, graf.first, graf.second, graf.H);
      std::fprintf(stderr, "bench_descriptors: %s done\n", name.c_str());
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    auto header = [&](const char* first) {
      std::printf("| %s |", first);
      for (const auto& c : columns) std::printf(" %s |", c.c_str());
      std::printf("\n|---|");
      for (std::size_t c = 0; c < columns.size(); ++c) std::printf("---:|");
      std::printf("\n");
    };
    auto table = [&](const char* title, auto value) {
      std::printf("\n%s\n\n", title);
      header("descriptor");
      for (const auto& name : opt.descriptors) {
        std::printf("| %s |", labels[name].c_str());
        for (const auto& c : columns) std::printf(" %s |", value(results[name][c], c).c_str());
        std::printf("\n");
      }
    };

    std::printf("# bench_descriptors\n\n");
    std::printf(
        "ukbench images %s (%zu, %dx%d) against synthetic warps, plus graf1 -> graf3 (%dx%d, real "
        "homography H13); at most %u keypoints per image, nearest neighbour by exact Hamming distance "
        "(kernel %s), correct within 3 px of the projection. Counts pooled over the images. %.1f s.\n",
        image_list.c_str(), images.size(), images.front().cols, images.front().rows, graf.first.cols, graf.first.rows,
        opt.max_features, vpr::hamming::active().name, seconds);
    table("Precision (correct / counted keypoints):",
          [](const MatchingResult& r, const std::string&) { return fmt(r.precision(), 3); });
    table("Random bit strings on the same keypoints (chance level):",
          [](const MatchingResult& r, const std::string&) { return fmt(r.random_precision(), 4); });
    table("Detector repeatability (counted keypoints with any second-image keypoint within 3 px; the ceiling):",
          [](const MatchingResult& r, const std::string&) { return fmt(r.repeatability(), 3); });
    table("Precision / repeatability (how often the descriptor finds a match the detector made possible):",
          [](const MatchingResult& r, const std::string&) {
            return r.repeatable ? fmt(static_cast<double>(r.correct) / static_cast<double>(r.repeatable), 3)
                                : std::string("-");
          });
    table("Precision / random baseline:", [](const MatchingResult& r, const std::string&) {
      return r.random_correct ? fmt(r.precision() / r.random_precision(), 0) + "x"
                              : std::string(r.correct ? "inf" : "-");
    });
    table("Counted keypoints per image pair (mean):", [&](const MatchingResult& r, const std::string& c) {
      const std::size_t pairs = c == "graf1->3" ? 1 : images.size();
      return fmt(static_cast<double>(r.matches) / static_cast<double>(pairs), 0);
    });
    std::printf("\n(The graf column is one pair, not a mean over %zu.)\n", images.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_descriptors: %s\n", e.what());
    return 1;
  }
}

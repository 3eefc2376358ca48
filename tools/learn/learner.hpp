// What the table and model learners (learn_freak_pairs.cpp, learn_ldahash.cpp, learn_binboost.cpp)
// share: their command line on the tools' CLI layer (vpr::cli::Tool: exit codes, messages, -t, --seed,
// --progress), the --pair option, the training patch pairs and the pieces of the tables they write.
// These are programs of the project, not library code: nothing here is installed.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "vpr/cli/tool.hpp"
#include "vpr/core/error.hpp"
#include "vpr/features/extractor.hpp"
#include "vpr/features/image.hpp"
#include "vpr/features/patch_pairs.hpp"
#include "vpr/features/warp.hpp"
#include "vpr/io/byte_io.hpp"

namespace vpr::learn {

// The options every learner has: -o OUTPUT (required) and the training images (positional); the
// learner's defaults of --seed and -t (the committed tables' settings) replace the tools' 0.
struct CommonLearnerOptions {
  std::string output;
  std::vector<std::string> images;
};
inline void add_learner_options(cli::Tool& tool, CommonLearnerOptions& o, std::uint64_t seed, unsigned threads) {
  tool.app().add_option("-o,--output", o.output, "the C++ table to write (appears only when complete)")->required();
  tool.app().add_option("images", o.images, "training images");
  tool.common().seed = seed;
  tool.common().threads = threads;
}

// An integer option whose value must lie in [lo, hi] (a usage error otherwise).
template <class T>
CLI::Option* add_bounded(CLI::App& app, const std::string& name, T& value, const std::string& help, T lo, T hi) {
  return app.add_option(name, value, help)->check(CLI::Range(lo, hi))->capture_default_str();
}

// A real image pair given as --pair FIRST SECOND HOMOGRAPHY NODE.
struct PairFiles {
  std::string first, second, homography, node;
};

// --pair FIRST SECOND HOMOGRAPHY NODE, repeatable: the four words of each use, in order.
inline CLI::Option* add_pair_option(CLI::App& app, std::vector<std::string>& words) {
  return app
      .add_option("--pair", words,
                  "a real image pair: FIRST SECOND HOMOGRAPHY NODE (OpenCV XML/YAML matrix node); repeatable")
      ->expected(4)
      ->allow_extra_args(false)  // exactly four words per --pair: the images follow
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll)
      ->type_name("FIRST SECOND HOMOGRAPHY NODE");
}
inline std::vector<PairFiles> pair_files(const std::vector<std::string>& words) {
  if (words.size() % 4 != 0) throw UsageError("--pair takes four values: FIRST SECOND HOMOGRAPHY NODE");
  std::vector<PairFiles> pairs;
  for (std::size_t i = 0; i < words.size(); i += 4)
    pairs.push_back({words[i], words[i + 1], words[i + 2], words[i + 3]});
  return pairs;
}

// The patch pairs of the training images and real pairs (make_patch_pairs) with the keypoints of
// `extractor` (vpr-extract's), with the tool's progress bar. OpenCV's own threads are set to 1.
inline features::PatchPairs training_pairs(const cli::Tool& tool, const std::vector<std::string>& image_paths,
                                           const std::vector<PairFiles>& pairs, int views,
                                           const features::WarpSampling& sampling,
                                           const features::Extractor& extractor) {
  const features::KeypointFn detect = [&](const cv::Mat& gray) { return extractor.keypoints(gray); };
  features::set_opencv_threads(1);
  std::vector<cv::Mat> images;
  for (const std::string& path : image_paths) images.push_back(features::load_gray(path));
  std::vector<features::RealPair> real;
  for (const PairFiles& p : pairs)
    real.push_back(
        {features::load_gray(p.first), features::load_gray(p.second), features::read_homography(p.homography, p.node)});
  cli::ProgressBar progress = tool.progress("patch pairs", "view pairs");
  features::PatchPairs data = features::make_patch_pairs(images, views, sampling, real, detect, features::PairOptions{},
                                                         tool.common().seed, tool.threads(), progress.callback());
  progress.finish();
  return data;
}

// v with `digits` decimals.
inline std::string fixed(double v, int digits) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

// A C++ float literal in hexadecimal: exact.
inline std::string hex_float(float f) {
  char text[40];
  std::snprintf(text, sizeof text, "%af", static_cast<double>(f));
  return text;
}

// The list of training images, four per comment line, after "// Training images (N):".
inline void write_image_list(std::ostream& out, const std::vector<std::string>& images) {
  out << "// Training images (" << images.size() << "):\n";
  for (std::size_t i = 0; i < images.size(); i += 4) {
    out << "//  ";
    for (std::size_t j = i; j < std::min(i + 4, images.size()); ++j) out << " " << images[j];
    out << "\n";
  }
}

// The table header's end of the command line (every --pair, then " IMAGE...") and its list of
// training images.
inline void write_training_data(std::ostream& out, const std::vector<PairFiles>& pairs,
                                const std::vector<std::string>& images) {
  for (const PairFiles& p : pairs)
    out << " --pair " << p.first << " " << p.second << " " << p.homography << " " << p.node;
  out << " IMAGE...\n";
  write_image_list(out, images);
}

// Writes a finished table to `path`: a temporary name, renamed when complete (vpr::io::ByteSink), so
// a failed run leaves no half table; then says so on stderr.
inline void write_table(const std::string& path, const std::string& text) {
  io::ByteSink sink(path);
  sink.write(text);
  sink.commit();
  std::cerr << "wrote " << path << "\n";
}

}  // namespace vpr::learn

// vpr-extract: keypoints and binary descriptors from images (docs/vpr-extract.md).
#include "extract.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/features/extract_images.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>

namespace vpr::tools {

namespace {

struct ExtractCli {
  std::vector<std::string> images;
  std::vector<std::string> lists;
  bool skip_unreadable = false;
  image::Limits limits;
};

}  // namespace

int RunExtract(int argc, char** argv) {
  cli::Tool tool("vpr-extract",
                 "Detect keypoints and compute binary descriptors for each image; write one record per image,\n"
                 "in input order, to a descriptor set (stream by default, HDF5 for .h5, text for .jsonl).");
  ExtractCli cli_opt;
  features::ExtractorOptions ex;
  auto& app = tool.app();
  app.add_option("images", cli_opt.images,
                 "images to read (PNG, JPEG, PNM, BMP, TIFF, WebP); the names are kept as given");
  app.add_option("-l,--list", cli_opt.lists,
                 "file with one image per line, relative to the list's folder unless absolute; '#' comments "
                 "and blank lines are ignored; '-' = stdin (may be repeated)");
  app.add_option("-d,--descriptor", ex.descriptor, "descriptor and its parameters, NAME[:key=value,...] (listed below)")
      ->capture_default_str();
  app.footer(features::descriptors_help());
  app.add_option("--detector", ex.detector,
                 "fast, orb, brisk, akaze or sift (default: orb for orb, brisk for brisk, akaze for akaze, fast for "
                 "brief, freak and binboost, sift for ldahash)");
  app.add_option("-n,--max-features", ex.max_features, "keep the N strongest keypoints by response")
      ->capture_default_str();
  app.add_option("--fast-threshold", ex.fast_threshold, "FAST detector threshold")->capture_default_str();
  app.add_option("--brisk-threshold", ex.brisk_threshold, "BRISK detector threshold")->capture_default_str();
  app.add_option("--akaze-threshold", ex.akaze_threshold, "A-KAZE detector response threshold")->capture_default_str();
  app.add_option("--orb-features", ex.orb_features,
                 "keypoints the ORB detector looks for before the strongest are kept (0 = 1.25 x max-features)")
      ->capture_default_str();
  app.add_flag("--skip-unreadable", cli_opt.skip_unreadable,
               "report unreadable images on stderr, record them in the history and go on (default: stop with exit 1)");
  tool.add_max_pixels_option(cli_opt.limits.max_pixels);
  tool.add_output_options();

  return tool.run(argc, argv, [&] {
    std::vector<features::ImageEntry> entries = features::image_arguments(cli_opt.images);
    for (const auto& list : cli_opt.lists) {
      if (list != "-" && !std::filesystem::exists(list)) throw UsageError(list + ": no such image list");
      auto listed = features::read_image_list(list);
      if (listed.empty()) tool.warn(list + ": the list names no images");
      entries.insert(entries.end(), listed.begin(), listed.end());
    }
    if (entries.empty()) throw UsageError("no images given (name them, or give --list FILE)");
    const features::Extractor extractor(ex);
    const unsigned threads = tool.threads();
    features::set_opencv_threads(1);  // parallel across images instead

    // ids are positions in the input, so an image keeps its id whether or not others are skipped.
    std::vector<std::size_t> ids(entries.size());
    for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = i;
    nlohmann::json details = {{"images", entries.size()}};
    if (cli_opt.skip_unreadable) {
      // The header (and its history) comes first in a stream, so unreadable images are found before
      // anything is written: one decoding pass, in parallel, keeping nothing.
      auto bar = tool.progress("vpr-extract: checking", "images");
      features::Readable readable = features::find_readable(entries, cli_opt.limits, threads, bar.callback());
      bar.finish();
      nlohmann::json list = nlohmann::json::array();
      for (const auto& s : readable.unreadable) {
        tool.warn("skipping " + s.error);
        list.push_back({{"name", s.name}, {"error", s.error}});
      }
      details["skipped"] = std::move(list);
      ids = std::move(readable.positions);
      if (ids.empty()) throw Error("none of the " + std::to_string(entries.size()) + " images is readable");
    }

    Header header = extractor.header();
    tool.add_history(header, details);
    auto writer = tool.open_output(header);
    auto bar = tool.progress("vpr-extract", "images");
    const auto start = std::chrono::steady_clock::now();
    const features::ExtractStats stats =
        features::extract_images(entries, ids, cli_opt.limits, extractor, *writer, threads, bar.callback());
    writer->finish();
    bar.finish();
    const double seconds = seconds_since(start);
    char line[256];
    std::snprintf(line, sizeof line, "%zu images, %llu descriptors (%s, %u bits) in %.2f s (%.1f images/s)",
                  stats.images, static_cast<unsigned long long>(stats.descriptors), extractor.type().c_str(),
                  extractor.bits(), seconds, seconds > 0 ? static_cast<double>(stats.images) / seconds : 0.0);
    std::string summary = line;
    if (stats.short_images > 0)
      summary += "; " + std::to_string(stats.short_images) + " gave fewer than " + std::to_string(ex.max_features) +
                 " keypoints (fewest: " + std::to_string(stats.fewest) + ")";
    tool.info(summary);
  });
}

}  // namespace vpr::tools

// vpr-augment: embed cues into the binary descriptors of a descriptor set (docs/vpr-augment.md).
#include "augment.hpp"

#include <chrono>
#include <cstdio>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/cues/augmenter.hpp>
#include <vpr/cues/cue_spec.hpp>

namespace vpr::tools {

namespace {

struct AugmentCli {
  std::string input = "-";
  std::vector<std::string> cues;
  std::uint32_t weight = 1;
  std::string mode = "append";
  std::string out_of_range = "error";
};

}  // namespace

int RunAugment(int argc, char** argv) {
  cli::Tool tool("vpr-augment",
                 "Embed cues (keypoint coordinates, semantic labels, depth, per-image values) into the binary\n"
                 "descriptors of a descriptor set (paper sec. III) and write the augmented set, in input order.");
  AugmentCli o;
  auto& app = tool.app();
  tool.add_input_option(o.input);
  app.add_option("-c,--cue", o.cues,
                 "cue to add (repeatable), NAME:ARG[,key=value,...] (listed below; formats/cues.md)")
      ->required()
      ->allow_extra_args(false);  // --cue SPEC takes one value, so '--cue kc:9x9 -' leaves '-' as the input
  app.footer(cues::cues_help());
  app.add_option("-w,--weight", o.weight,
                 "weight (the paper's lambda) of every cue without weight=: copies appended, or the multiplier of "
                 "the cue distance in weighted mode; 0 ignores the cue")
      ->capture_default_str();
  app.add_option("-m,--mode", o.mode,
                 "mode of every cue without mode=: append (the paper: W copies appended, any Hamming search uses "
                 "them) or weighted (one copy in the cue bits; searches add W times its distance)")
      ->check(CLI::IsMember({"append", "weighted"}))
      ->capture_default_str();
  app.add_option("--out-of-range", o.out_of_range,
                 "a keypoint outside the image, a label >= N or a value outside [min, max): error (exit 1 naming the "
                 "image and keypoint) or clamp (to the nearest interval or class, counted on stderr)")
      ->check(CLI::IsMember({"error", "clamp"}))
      ->capture_default_str();
  image::Limits limits;  // of the label and depth maps
  tool.add_max_pixels_option(limits.max_pixels);
  tool.add_output_options();

  return tool.run(argc, argv, [&] {
    cues::AugmentOptions opt;
    for (const auto& text : o.cues) opt.cues.push_back(cues::parse_cue_spec(text));
    opt.weight = o.weight;
    if (o.weight > cues::kMaxBits)
      throw UsageError("--weight " + std::to_string(o.weight) + " is out of range (0.." +
                       std::to_string(cues::kMaxBits) + ")");
    opt.mode = cues::parse_mode(o.mode, "--mode");
    opt.out_of_range = cues::parse_out_of_range(o.out_of_range, "--out-of-range");
    opt.limits = limits;

    auto reader = io::open_reader(o.input);
    const cues::Augmenter augmenter(reader->header(), opt, reader->name());
    Header header = augmenter.header();
    nlohmann::json specs = nlohmann::json::array();
    for (std::size_t k = 0; k < augmenter.added(); ++k) specs.push_back(augmenter.layout(k).spec);
    tool.add_history(header, {{"input", reader->name()},
                              {"cues", specs},
                              {"out_of_range", o.out_of_range},
                              {"augmented_bits", header.augmented_bits()}});
    auto writer = tool.open_output(header);
    auto bar = tool.progress("vpr-augment", "images");
    const auto start = std::chrono::steady_clock::now();
    const cues::AugmentStats stats = cues::augment_stream(*reader, *writer, augmenter, tool.threads(), bar.callback());
    writer->finish();
    bar.finish();
    const double seconds = seconds_since(start);

    char line[256];
    std::snprintf(line, sizeof line, "%llu images, %llu descriptors in %.2f s (%.0f descriptors/s): ",
                  static_cast<unsigned long long>(stats.images), static_cast<unsigned long long>(stats.keypoints),
                  seconds, seconds > 0 ? static_cast<double>(stats.keypoints) / seconds : 0.0);
    char threshold[96];
    std::snprintf(threshold, sizeof threshold, "; augmented length %llu bits (10%% threshold %.1f)",
                  static_cast<unsigned long long>(header.augmented_bits()),
                  0.1 * static_cast<double>(header.augmented_bits()));
    tool.info(line + header.layout_string() + threshold);
    std::string clamped;
    for (std::size_t k = 0; k < augmenter.added(); ++k)
      if (k < stats.clamped.size() && stats.clamped[k] > 0)
        clamped += (clamped.empty() ? "" : "; ") + augmenter.layout(k).name + ": " + std::to_string(stats.clamped[k]) +
                   " " + augmenter.clamp_unit(k);
    if (!clamped.empty()) tool.warn("out-of-range values clamped: " + clamped);
  });
}

}  // namespace vpr::tools

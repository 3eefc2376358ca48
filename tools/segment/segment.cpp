// vpr-segment: label maps for the semantic-label cue (docs/vpr-segment.md).
#include "segment.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/core/params.hpp>
#include <vpr/core/utc_time.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/segment/label_maps.hpp>
#include <vpr/segment/segmenter.hpp>

namespace vpr::tools {

namespace {

namespace fs = std::filesystem;

struct SegmentCli {
  std::vector<std::string> images;
  std::vector<std::string> lists;
  std::string output;
  std::string model;
  std::string input_size;
  std::string mean = "0,0,0";
  double scale = 1.0;
  bool swap_rb = false;
  unsigned classes = 12;
  std::string class_names;
  bool skip_unreadable = false;
  image::Limits limits;
};

// The result of one image: the PNG bytes, or why it was skipped.
struct Made {
  std::vector<unsigned char> png;
  std::optional<std::string> skipped;
};

// A number of --mean or --input-size (vpr::parse_number), or a usage error naming the option.
double option_number(const std::string& text, const std::string& what) {
  const auto v = vpr::parse_number<double>(text);
  if (!v) throw UsageError(what + ": '" + text + "' " + number_problem<double>(text));
  return *v;
}

// The labeller the options ask for: the ONNX network of --model, else the built-in one.
std::unique_ptr<segment::Labeller> make_labeller(const SegmentCli& o, const CLI::App& app) {
  if (o.model.empty()) {
    for (const auto* opt : {"--input-size", "--class-names", "--swap-rb"})
      if (app.count(opt) > 0) throw UsageError(std::string(opt) + " needs --model");
    if (app.count("--mean") > 0 || app.count("--scale") > 0) throw UsageError("--mean and --scale need --model");
    segment::BuiltinOptions b;
    b.classes = o.classes;
    return segment::make_builtin(b);
  }
  segment::DnnOptions d;
  d.model = o.model;
  d.classes = o.classes;
  d.scale = o.scale;
  d.swap_rb = o.swap_rb;
  const auto m = split(o.mean, ',');
  if (m.size() != 3) throw UsageError("--mean '" + o.mean + "': expected R,G,B");
  for (std::size_t k = 0; k < 3; ++k) d.mean[k] = option_number(m[k], "--mean");
  if (!o.input_size.empty()) {
    const auto wh = split(o.input_size, 'x');
    if (wh.size() != 2) throw UsageError("--input-size '" + o.input_size + "': expected WxH, e.g. 480x360");
    const double w = option_number(wh[0], "--input-size"), h = option_number(wh[1], "--input-size");
    if (w < 1 || h < 1 || w > 65536 || h > 65536 || w != std::floor(w) || h != std::floor(h))
      throw UsageError("--input-size '" + o.input_size + "': width and height must be whole numbers 1..65536");
    d.input_width = static_cast<int>(w);
    d.input_height = static_cast<int>(h);
  }
  if (!o.class_names.empty()) d.class_names = segment::read_class_names(o.class_names);
  return segment::make_dnn(d);
}

}  // namespace

int RunSegment(int argc, char** argv) {
  cli::Tool tool("vpr-segment",
                 "Write one label map per image (8-bit PNG, pixel = class id) into a folder, for vpr-augment's\n"
                 "label cue, and DIR/classes.json with the class names and how the maps were made: an ONNX\n"
                 "network through OpenCV's dnn module (--model), or the built-in colour/texture labeller.");
  SegmentCli o;
  auto& app = tool.app();
  app.add_option("images", o.images, "images to read (PNG, JPEG, PNM, BMP, TIFF, WebP); names are kept as given");
  app.add_option("-l,--list", o.lists,
                 "file with one image per line, relative to the list's folder unless absolute; '#' comments "
                 "and blank lines are ignored; '-' = stdin (may be repeated)");
  app.add_option("-o,--output", o.output, "folder for the maps (DIR/{dir}/{stem}.png) and DIR/classes.json")
      ->required();
  app.add_option("--model", o.model, "ONNX segmentation network (default: the built-in labeller)");
  app.add_option("--input-size", o.input_size, "network input WxH (default: each image's own size)");
  app.add_option("--mean", o.mean, "R,G,B mean subtracted from the network input before scaling")
      ->capture_default_str();
  app.add_option("--scale", o.scale, "factor applied to the network input after the mean")->capture_default_str();
  app.add_flag("--swap-rb", o.swap_rb, "feed the network RGB instead of OpenCV's BGR");
  app.add_option("--classes", o.classes, "number of classes, 2..256 (a model's output channels)")
      ->capture_default_str();
  app.add_option("--class-names", o.class_names, "file with one class name per line (with a model)");
  app.add_flag("--skip-unreadable", o.skip_unreadable,
               "report unreadable images on stderr, list them in classes.json and go on (default: stop with exit 1)");
  tool.add_max_pixels_option(o.limits.max_pixels);

  return tool.run(argc, argv, [&] {
    std::vector<features::ImageEntry> entries = features::image_arguments(o.images);
    for (const auto& list : o.lists) {
      if (list != "-" && !fs::exists(list)) throw UsageError(list + ": no such image list");
      auto listed = features::read_image_list(list);
      if (listed.empty()) tool.warn(list + ": the list names no images");
      entries.insert(entries.end(), listed.begin(), listed.end());
    }
    if (entries.empty()) throw UsageError("no images given (name them, or give --list FILE)");
    if (o.output.empty()) throw UsageError("-o: empty folder name");
    while (o.output.size() > 1 && o.output.back() == '/') o.output.pop_back();

    std::vector<std::string> names;
    for (const auto& e : entries) names.push_back(e.name);
    const std::vector<std::string> outputs = segment::map_paths(o.output, names);
    const std::unique_ptr<segment::Labeller> labeller = make_labeller(o, app);

    // The maps and classes.json appear together, or none of them and no folder this run made.
    io::OutputSet files;
    files.create_folder(o.output);
    const unsigned threads = tool.threads();
    features::set_opencv_threads(1);  // parallel across images instead
    auto bar = tool.progress("vpr-segment", "images");
    const auto start = std::chrono::steady_clock::now();
    segment::LabelMaps maps;
    parallel_ordered<Made>(
        entries.size(), threads, 0,
        [&](std::size_t i) {
          Made made;
          cv::Mat image;
          try {
            image = segment::load_color(entries[i].path, o.limits);
          } catch (const Error& e) {
            if (!o.skip_unreadable) throw;
            made.skipped = e.what();
            return made;
          }
          made.png = segment::encode_png(labeller->label(image));
          return made;
        },
        [&](std::size_t i, Made&& made) {
          if (made.skipped) {
            tool.warn("skipping " + *made.skipped);
            maps.skipped.push_back({entries[i].name, *made.skipped});
          } else {
            files.create_folder(fs::path(outputs[i]).parent_path().string());
            files.write(outputs[i], made.png.data(), made.png.size());
            ++maps.images;
          }
          bar.update(i + 1, entries.size());
        });
    bar.finish();
    if (maps.images == 0) throw Error("none of the " + std::to_string(entries.size()) + " images is readable");

    const nlohmann::json how = labeller->description();
    maps.classes = labeller->classes();
    maps.names = labeller->class_names();
    maps.labeller = how.at("labeller").get<std::string>();
    maps.parameters = how.at("parameters");
    maps.pattern = segment::map_pattern(o.output);
    maps.cue = segment::label_cue(maps.classes, o.output);
    if (!tool.common().no_history) maps.history.push_back(tool.provenance());
    files.write(o.output + "/classes.json", segment::classes_text(maps));
    files.commit();

    const double seconds = seconds_since(start);
    char line[256];
    std::snprintf(line, sizeof line, "%llu label maps (%s, %u classes) in %.2f s (%.1f images/s)",
                  static_cast<unsigned long long>(maps.images), o.model.empty() ? "built-in labeller" : "ONNX model",
                  maps.classes, seconds, seconds > 0 ? static_cast<double>(maps.images) / seconds : 0.0);
    tool.info(line);
    tool.info("use them with: vpr-augment --cue '" + maps.cue + "'");
  });
}

}  // namespace vpr::tools

// vpr-segment: label maps for the semantic-label cue (docs/vpr-segment.md).
#include "segment.hpp"

#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/byte_io.hpp>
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
};

// The result of one image: the PNG bytes, or why it was skipped.
struct Made {
  std::vector<unsigned char> png;
  std::optional<std::string> skipped;
};

double parse_number(const std::string& text, const std::string& what) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, err] = std::from_chars(text.data(), end, v);
  if (text.empty() || err != std::errc() || ptr != end || !std::isfinite(v))
    throw UsageError(what + ": '" + text + "' is not a number");
  return v;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t at = 0;
  for (;;) {
    const auto next = s.find(sep, at);
    out.push_back(s.substr(at, next == std::string::npos ? std::string::npos : next - at));
    if (next == std::string::npos) return out;
    at = next + 1;
  }
}

// DIR/{dir}/{stem}.png for an image name, as vpr-augment's map=PATTERN expands it (formats/cues.md sec. 5).
std::string map_path(const std::string& dir, const std::string& name) {
  const fs::path p(name);
  const std::string parent = p.parent_path().string();
  return dir + "/" + (parent.empty() ? std::string(".") : parent) + "/" + p.stem().string() + ".png";
}

void write_file(const std::string& path, const void* data, std::size_t n) {
  io::AtomicFile file(path);
  io::write_fd(file.fd(), data, n, path);
  file.commit();
}

}  // namespace

int RunSegment(int argc, char** argv) {
  cli::Tool tool("vpr-segment",
                 "Write one label map per image (8-bit PNG, pixel = class id) into a folder, for vpr-augment's\n"
                 "label cue, and DIR/classes.json with the class names and how the maps were made: an ONNX\n"
                 "network through OpenCV's dnn module (--model), or the built-in colour/texture labeller.");
  SegmentCli o;
  auto& app = tool.app();
  app.add_option("images", o.images, "images to read (PNG, JPEG, PGM/PPM, TIFF, ...); names are kept as given");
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

    // Output paths: unique, and inside DIR.
    std::vector<std::string> outputs;
    std::map<std::string, std::string> seen;
    for (const auto& e : entries) {
      for (const auto& part : fs::path(e.name))
        if (part == "..")
          throw UsageError("image '" + e.name + "': a name with '..' would put its map outside " + o.output +
                           " (give names relative to a folder above the images, e.g. with --list)");
      outputs.push_back(map_path(o.output, e.name));
      auto [it, fresh] = seen.emplace(outputs.back(), e.name);
      if (!fresh)
        throw UsageError("images '" + it->second + "' and '" + e.name + "' would both get the map " + outputs.back());
    }

    std::unique_ptr<segment::Labeller> labeller;
    if (!o.model.empty()) {
      segment::DnnOptions d;
      d.model = o.model;
      d.classes = o.classes;
      d.scale = o.scale;
      d.swap_rb = o.swap_rb;
      const auto m = split(o.mean, ',');
      if (m.size() != 3) throw UsageError("--mean '" + o.mean + "': expected R,G,B");
      for (std::size_t k = 0; k < 3; ++k) d.mean[k] = parse_number(m[k], "--mean");
      if (!o.input_size.empty()) {
        const auto wh = split(o.input_size, 'x');
        if (wh.size() != 2) throw UsageError("--input-size '" + o.input_size + "': expected WxH, e.g. 480x360");
        const double w = parse_number(wh[0], "--input-size"), h = parse_number(wh[1], "--input-size");
        if (w < 1 || h < 1 || w > 65536 || h > 65536 || w != std::floor(w) || h != std::floor(h))
          throw UsageError("--input-size '" + o.input_size + "': width and height must be whole numbers 1..65536");
        d.input_width = static_cast<int>(w);
        d.input_height = static_cast<int>(h);
      }
      if (!o.class_names.empty()) d.class_names = segment::read_class_names(o.class_names);
      labeller = segment::make_dnn(d);
    } else {
      for (const auto* opt : {"--input-size", "--class-names", "--swap-rb"})
        if (app.count(opt) > 0) throw UsageError(std::string(opt) + " needs --model");
      if (app.count("--mean") > 0 || app.count("--scale") > 0) throw UsageError("--mean and --scale need --model");
      segment::BuiltinOptions b;
      b.classes = o.classes;
      labeller = segment::make_builtin(b);
    }

    std::error_code ec;
    fs::create_directories(o.output, ec);
    if (ec || !fs::is_directory(o.output)) throw IoError(o.output + ": cannot create the folder: " + ec.message());

    const unsigned threads = tool.threads();
    features::set_opencv_threads(1);  // parallel across images instead
    auto bar = tool.progress("vpr-segment", "images");
    const auto start = std::chrono::steady_clock::now();
    std::size_t written = 0;
    nlohmann::json skipped = nlohmann::json::array();
    parallel_ordered<Made>(
        entries.size(), threads, 0,
        [&](std::size_t i) {
          Made made;
          cv::Mat image;
          try {
            image = segment::load_color(entries[i].path);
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
            skipped.push_back({{"name", entries[i].name}, {"error", *made.skipped}});
          } else {
            const fs::path parent = fs::path(outputs[i]).parent_path();
            fs::create_directories(parent, ec);
            if (ec) throw IoError(parent.string() + ": cannot create the folder: " + ec.message());
            write_file(outputs[i], made.png.data(), made.png.size());
            ++written;
          }
          bar.update(i + 1, entries.size());
        });
    bar.finish();
    if (written == 0) throw Error("none of the " + std::to_string(entries.size()) + " images is readable");

    const std::string pattern = o.output + "/{dir}/{stem}.png";
    const std::string cue = "label:" + std::to_string(labeller->classes()) + ",map=" + pattern;
    nlohmann::json classes = labeller->description();
    classes["classes"] = labeller->classes();
    classes["names"] = labeller->class_names();
    classes["pattern"] = pattern;
    classes["cue"] = cue;
    classes["images"] = written;
    classes["skipped"] = std::move(skipped);
    if (!tool.common().no_history) {
      const auto p = tool.provenance();
      classes["history"] = nlohmann::json::array(
          {{{"program", p.program}, {"version", p.version}, {"argv", p.argv}, {"time", p.time}}});
    }
    const std::string text = classes.dump(2) + "\n";
    write_file(o.output + "/classes.json", text.data(), text.size());

    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    char line[256];
    std::snprintf(line, sizeof line, "%zu label maps (%s, %u classes) in %.2f s (%.1f images/s)", written,
                  o.model.empty() ? "built-in labeller" : "ONNX model", labeller->classes(), seconds,
                  seconds > 0 ? static_cast<double>(written) / seconds : 0.0);
    tool.info(line);
    tool.info("use them with: vpr-augment --cue '" + cue + "'");
  });
}

}  // namespace vpr::tools

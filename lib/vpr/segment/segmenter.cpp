// Implements segmenter.hpp (docs/vpr-segment.md).
#include <vpr/segment/segmenter.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/image/mat.hpp>

namespace vpr::segment {

namespace {

// A whole file through the one bounded reader (vpr::image::read_file): the model up to 2 GiB (the
// limit of ONNX's protobuf encoding), the class names up to 1 MiB.
constexpr std::uint64_t kMaxModelBytes = std::uint64_t{2} << 30;
constexpr std::uint64_t kMaxClassNameBytes = std::uint64_t{1} << 20;
std::vector<unsigned char> read_bytes(const std::string& path, const std::string& what, std::uint64_t max_bytes) {
  return image::read_file(path, max_bytes, false, what);
}

// OpenCV 4.6 builds its colour-conversion tables on the first BGR->Lab cvtColor behind a plain
// `static bool initialized` (initLabTabs in imgproc's color_lab.cpp), with no lock: two threads making
// their first conversion at once both build the tables, race on them, and the loser's (4.7 MB) are
// leaked, which LeakSanitizer reported for vpr-segment -t 2. Converting one pixel once, under a C++
// static's thread-safe initialisation, builds them before any labeller can run on several threads.
void build_opencv_lab_tables() {
  static const bool built = [] {
    cv::Mat lab;
    cv::cvtColor(cv::Mat(1, 1, CV_32FC3, cv::Scalar::all(0.5)), lab, cv::COLOR_BGR2Lab);
    return true;
  }();
  (void)built;
}

// The built-in labeller: class = colour + colours * texture (docs/vpr-segment.md).
class BuiltinLabeller final : public Labeller {
 public:
  explicit BuiltinLabeller(const BuiltinOptions& o) : o_(o) {
    if (o.classes < 2 || o.classes > 256)
      throw UsageError("--classes " + std::to_string(o.classes) + ": the built-in labeller needs 2..256 classes");
    textures_ = o.classes >= 4 ? 2 : 1;
    colours_ = o.classes / textures_;
    greys_ = (colours_ + 1) / 2;
    hues_ = colours_ - greys_;
    build_opencv_lab_tables();  // before label() runs on several threads
  }

  cv::Mat label(const cv::Mat& bgr) const override {
    CV_Assert(bgr.type() == CV_8UC3);
    cv::Mat f, lab;
    bgr.convertTo(f, CV_32FC3, 1.0 / 255.0);
    cv::GaussianBlur(f, f, cv::Size(0, 0), o_.sigma, o_.sigma, cv::BORDER_REFLECT);
    cv::cvtColor(f, lab, cv::COLOR_BGR2Lab);  // L in [0, 100], a and b about [-127, 127]
    cv::Mat energy;
    if (textures_ > 1) {
      std::vector<cv::Mat> ch;
      cv::split(lab, ch);
      cv::Mat gx, gy;
      cv::Sobel(ch[0], gx, CV_32F, 1, 0, 3, 1.0 / 8.0, 0, cv::BORDER_REFLECT);
      cv::Sobel(ch[0], gy, CV_32F, 0, 1, 3, 1.0 / 8.0, 0, cv::BORDER_REFLECT);
      cv::magnitude(gx, gy, energy);
      cv::GaussianBlur(energy, energy, cv::Size(0, 0), o_.texture_sigma, o_.texture_sigma, cv::BORDER_REFLECT);
    }
    cv::Mat out(bgr.size(), CV_8UC1);
    for (int y = 0; y < lab.rows; ++y) {
      const auto* p = lab.ptr<cv::Vec3f>(y);
      const float* e = textures_ > 1 ? energy.ptr<float>(y) : nullptr;
      auto* o = out.ptr<unsigned char>(y);
      for (int x = 0; x < lab.cols; ++x) {
        const double l = p[x][0], a = p[x][1], b = p[x][2];
        unsigned colour;
        if (std::hypot(a, b) < o_.chroma_threshold) {
          const auto level = static_cast<long>(std::floor(l * greys_ / 100.0));
          colour = static_cast<unsigned>(std::clamp<long>(level, 0, static_cast<long>(greys_) - 1));
        } else {
          double h = std::atan2(b, a) * 180.0 / M_PI;
          if (h < 0) h += 360.0;
          const auto sector = static_cast<long>(std::floor(h * hues_ / 360.0));
          colour = greys_ + static_cast<unsigned>(std::clamp<long>(sector, 0, static_cast<long>(hues_) - 1));
        }
        const unsigned texture = (e != nullptr && static_cast<double>(e[x]) >= o_.texture_threshold) ? 1 : 0;
        o[x] = static_cast<unsigned char>(colour + colours_ * texture);
      }
    }
    return out;
  }

  unsigned classes() const override { return o_.classes; }

  std::vector<std::string> class_names() const override {
    std::vector<std::string> names(o_.classes, "unused");
    for (unsigned t = 0; t < textures_; ++t) {
      const std::string suffix = textures_ == 1 ? "" : (t == 0 ? " smooth" : " textured");
      for (unsigned g = 0; g < greys_; ++g)
        names[t * colours_ + g] = "grey L " + fmt(100.0 * g / greys_) + "-" + fmt(100.0 * (g + 1) / greys_) + suffix;
      for (unsigned h = 0; h < hues_; ++h)
        names[t * colours_ + greys_ + h] =
            "hue " + fmt(360.0 * h / hues_) + "-" + fmt(360.0 * (h + 1) / hues_) + suffix;
    }
    return names;
  }

  nlohmann::json description() const override {
    return {{"labeller", "builtin"},
            {"parameters",
             {{"classes", o_.classes},
              {"sigma", o_.sigma},
              {"chroma_threshold", o_.chroma_threshold},
              {"texture_sigma", o_.texture_sigma},
              {"texture_threshold", o_.texture_threshold},
              {"grey_levels", greys_},
              {"hue_sectors", hues_},
              {"texture_bins", textures_}}}};
  }

 private:
  static std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", std::round(v * 10.0) / 10.0);
    return buf;
  }
  BuiltinOptions o_;
  unsigned textures_ = 1, colours_ = 2, greys_ = 1, hues_ = 1;
};

// An ONNX network; cv::dnn::Net is not safe for concurrent forward(), so each call borrows a Net
// from a pool (one per thread in flight, each read from the same model bytes).
class DnnLabeller final : public Labeller {
 public:
  explicit DnnLabeller(const DnnOptions& o) : o_(o) {
    if (o.classes < 2 || o.classes > 256)
      throw UsageError("--classes " + std::to_string(o.classes) + ": a model needs 2..256 classes (8-bit maps)");
    if (!o.class_names.empty() && o.class_names.size() != o.classes)
      throw UsageError("the class names give " + std::to_string(o.class_names.size()) + " names for " +
                       std::to_string(o.classes) + " classes");
    if ((o.input_width == 0) != (o.input_height == 0) || o.input_width < 0 || o.input_height < 0)
      throw UsageError("--input-size: width and height must both be positive");
    bytes_ = read_bytes(o.model, "model", kMaxModelBytes);
    pool_.push_back(read_net());
  }

  cv::Mat label(const cv::Mat& bgr) const override {
    CV_Assert(bgr.type() == CV_8UC3);
    std::unique_ptr<cv::dnn::Net> net;
    {
      std::lock_guard lock(mutex_);
      if (!pool_.empty()) {
        net = std::move(pool_.back());
        pool_.pop_back();
      }
    }
    if (!net) net = read_net();
    const cv::Size size = o_.input_width > 0 ? cv::Size(o_.input_width, o_.input_height) : bgr.size();
    // blobFromImage subtracts the mean from the channels as fed (after the swap), then scales.
    const cv::Scalar mean =
        o_.swap_rb ? cv::Scalar(o_.mean[0], o_.mean[1], o_.mean[2]) : cv::Scalar(o_.mean[2], o_.mean[1], o_.mean[0]);
    const cv::Mat blob = cv::dnn::blobFromImage(bgr, o_.scale, size, mean, o_.swap_rb, false, CV_32F);
    cv::Mat scores;
    try {
      net->setInput(blob);
      scores = net->forward().clone();
    } catch (const cv::Exception& e) {
      throw FormatError(o_.model + ": inference failed: " + e.what());
    }
    {
      std::lock_guard lock(mutex_);
      pool_.push_back(std::move(net));
    }
    if (scores.dims != 4 || scores.size[0] != 1 || scores.depth() != CV_32F) {
      std::string shape;
      for (int d = 0; d < scores.dims; ++d) shape += (d ? " x " : "") + std::to_string(scores.size[d]);
      throw FormatError(o_.model + ": the model's output is " + shape +
                        "; expected 1 x classes x height x width (float scores per class)");
    }
    const int c = scores.size[1], h = scores.size[2], w = scores.size[3];
    if (c != static_cast<int>(o_.classes))
      throw FormatError(o_.model + ": the model's output has " + std::to_string(c) + " class channels, --classes is " +
                        std::to_string(o_.classes));
    cv::Mat small(h, w, CV_8UC1);
    const auto* s = scores.ptr<float>();
    const std::size_t plane = std::size_t(h) * std::size_t(w);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t at = std::size_t(y) * std::size_t(w) + std::size_t(x);
        int best = 0;
        float best_v = s[at];
        for (int k = 1; k < c; ++k) {
          const float v = s[std::size_t(k) * plane + at];
          if (v > best_v) {  // ties and NaN keep the lower class
            best_v = v;
            best = k;
          }
        }
        small.at<unsigned char>(y, x) = static_cast<unsigned char>(best);
      }
    if (small.size() == bgr.size()) return small;
    cv::Mat out;
    cv::resize(small, out, bgr.size(), 0, 0, cv::INTER_NEAREST);
    return out;
  }

  unsigned classes() const override { return o_.classes; }

  std::vector<std::string> class_names() const override {
    if (!o_.class_names.empty()) return o_.class_names;
    std::vector<std::string> names;
    for (unsigned k = 0; k < o_.classes; ++k) names.push_back("class_" + std::to_string(k));
    return names;
  }

  nlohmann::json description() const override {
    nlohmann::json p = {{"model", o_.model}, {"classes", o_.classes}, {"mean", {o_.mean[0], o_.mean[1], o_.mean[2]}},
                        {"scale", o_.scale}, {"swap_rb", o_.swap_rb}, {"resize", "nearest"}};
    if (o_.input_width > 0)
      p["input_size"] = {o_.input_width, o_.input_height};
    else
      p["input_size"] = "image";
    return {{"labeller", "onnx"}, {"parameters", std::move(p)}};
  }

 private:
  std::unique_ptr<cv::dnn::Net> read_net() const {
    auto net = std::make_unique<cv::dnn::Net>();
    try {
      *net = cv::dnn::readNetFromONNX(reinterpret_cast<const char*>(bytes_.data()), bytes_.size());
    } catch (const cv::Exception& e) {
      throw FormatError(o_.model + ": not a readable ONNX model: " + e.what());
    }
    if (net->empty()) throw FormatError(o_.model + ": not a readable ONNX model");
    net->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    return net;
  }
  DnnOptions o_;
  std::vector<unsigned char> bytes_;
  mutable std::mutex mutex_;
  mutable std::vector<std::unique_ptr<cv::dnn::Net>> pool_;
};

}  // namespace

std::unique_ptr<Labeller> make_builtin(const BuiltinOptions& options) {
  return std::make_unique<BuiltinLabeller>(options);
}

std::unique_ptr<Labeller> make_dnn(const DnnOptions& options) { return std::make_unique<DnnLabeller>(options); }

std::vector<std::string> read_class_names(const std::string& path) {
  const auto bytes = read_bytes(path, "", kMaxClassNameBytes);
  std::vector<std::string> names;
  std::string line;
  std::size_t number = 0;
  auto take = [&] {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto first = line.find_first_not_of(" \t");
    if (first != std::string::npos && line[first] != '#') {
      const auto last = line.find_last_not_of(" \t");
      names.push_back(line.substr(first, last - first + 1));
      // The names go into classes.json (JSON strings: UTF-8) and into messages.
      check_name(names.back(), path + ": line " + std::to_string(number), "class name");
    }
    line.clear();
  };
  for (unsigned char ch : bytes) {
    if (ch == '\n')
      take();
    else
      line += static_cast<char>(ch);
  }
  take();
  return names;
}

cv::Mat load_color(const std::string& path, const image::Limits& limits) {
  return image::load_mat(path, image::Mode::color, limits);
}

std::vector<unsigned char> encode_png(const cv::Mat& labels) {
  CV_Assert(labels.type() == CV_8UC1);
  return image::encode_png(labels);
}

}  // namespace vpr::segment

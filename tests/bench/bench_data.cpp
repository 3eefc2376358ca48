#include "bench_data.hpp"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>

namespace vpr::bench {

namespace {

namespace fs = std::filesystem;

constexpr std::uint32_t kMaxFlips = 4;  // a jittered copy flips 1..kMaxFlips random bits per descriptor

// The real images, in sequence order: the corridor reference and query traversals (consecutive frames
// of an indoor route), the ukbench objects (4 views each), the graffiti pair.
std::vector<std::string> real_image_paths() {
  const fs::path data = fs::path(VPR_SOURCE_DIR) / "tests" / "data";
  std::vector<std::string> paths;
  for (const char* list : {"ref.txt", "query.txt"}) {
    const fs::path file = data / "corridor" / list;
    std::ifstream in(file);
    if (!in) throw std::runtime_error("bench data: cannot read " + file.string());
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      paths.push_back((data / "corridor" / line).string());
    }
  }
  std::vector<std::string> ukbench;
  for (const auto& e : fs::directory_iterator(data / "ukbench_first56" / "images"))
    if (e.path().extension() == ".jpg") ukbench.push_back(e.path().string());
  std::sort(ukbench.begin(), ukbench.end());
  paths.insert(paths.end(), ukbench.begin(), ukbench.end());
  for (const char* name : {"graf1.png", "graf3.png"})
    paths.push_back((data / "opencv_graf_homography" / name).string());
  return paths;
}

// Copies row `from` of `src` into row `to` of `dst` with 1..kMaxFlips random bits flipped.
void jittered_copy(const BitMatrix& src, std::size_t from, BitMatrix& dst, std::size_t to, std::mt19937_64& rng) {
  std::copy_n(src.row(from), src.stride_words(), dst.row(to));
  const auto flips = 1 + static_cast<std::uint32_t>(rng() % kMaxFlips);
  for (std::uint32_t k = 0; k < flips; ++k) {
    const std::size_t bit = rng() % dst.bits();
    dst.set(to, bit, !dst.get(to, bit));
  }
}

}  // namespace

namespace {

// The real images padded (or cut) to per_image descriptors (jitter from rng), and their header.
std::vector<ImageRecord> base_images(std::size_t per_image, std::mt19937_64& rng, Header& header) {
  features::ExtractorOptions options;
  options.descriptor = "orb";
  options.max_features = 1000;
  const features::Extractor extractor(options);
  header = extractor.header();
  std::vector<ImageRecord> base;
  for (const std::string& path : real_image_paths()) {
    const ImageRecord r = extractor.extract(features::load_gray(path));
    const std::size_t n = r.size();
    if (n == 0) continue;
    ImageRecord b = ImageRecord::empty_for(header);
    b.width = r.width;
    b.height = r.height;
    b.descriptors.resize(per_image);
    for (std::size_t k = 0; k < per_image; ++k) {
      if (k < n) {
        std::copy_n(r.descriptors.row(k), r.descriptors.stride_words(), b.descriptors.row(k));
        b.keypoints.push_back(r.keypoints[k]);
      } else {
        jittered_copy(r.descriptors, k % n, b.descriptors, k, rng);
        b.keypoints.push_back(r.keypoints[k % n]);
      }
    }
    base.push_back(std::move(b));
  }
  if (base.empty()) throw std::runtime_error("bench data: no real image has keypoints");
  return base;
}

// Frames f = 0 .. images - 1, frame f a jittered copy of base image f * base.size() / images; `each`
// gets (frame, its base image) and returns false to stop.
void frames(const std::vector<ImageRecord>& base, const Header& header, std::size_t images, std::size_t per_image,
            std::mt19937_64& rng, const std::function<bool(ImageRecord&&, std::size_t)>& each) {
  for (std::size_t f = 0; f < images; ++f) {
    const std::size_t s = f * base.size() / images;
    const ImageRecord& src = base[s];
    ImageRecord frame = ImageRecord::empty_for(header);
    frame.id = f;
    char name[32];
    std::snprintf(name, sizeof name, "frame/%06zu", f);
    frame.name = name;
    frame.width = src.width;
    frame.height = src.height;
    frame.keypoints = src.keypoints;
    frame.descriptors.resize(per_image);
    for (std::size_t k = 0; k < per_image; ++k) jittered_copy(src.descriptors, k, frame.descriptors, k, rng);
    validate(frame, header, "bench data " + frame.name);
    if (!each(std::move(frame), s)) return;
  }
}

}  // namespace

Sequence kitti_scale_sequence(std::size_t images, std::size_t per_image, std::uint64_t seed) {
  Sequence seq;
  std::mt19937_64 rng(seed);
  const std::vector<ImageRecord> base = base_images(per_image, rng, seq.header);
  seq.images.reserve(images);
  frames(base, seq.header, images, per_image, rng, [&](ImageRecord&& frame, std::size_t s) {
    seq.source.push_back(s);
    seq.images.push_back(std::move(frame));
    return true;
  });
  return seq;
}

ScaleData scale_data(std::size_t images, std::size_t per_image, std::uint64_t seed) {
  ScaleData out;
  std::mt19937_64 rng(seed);
  out.base = base_images(per_image, rng, out.header);
  out.images = images;
  out.per_image = per_image;
  out.seed = seed;
  return out;
}

void for_each_frame(const ScaleData& data, const std::function<bool(ImageRecord&&, std::size_t)>& each,
                    std::uint64_t seed) {
  std::mt19937_64 rng(seed == 0 ? data.seed : seed);
  frames(data.base, data.header, data.images, data.per_image, rng, each);
}

std::vector<vpr::search::Hit> incremental_step(vpr::search::Index& index, const vpr::ImageRecord& frame,
                                               const vpr::search::QueryOptions& options, StepTimes& times) {
  using Clock = std::chrono::steady_clock;
  const auto seconds = [](Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
  };
  const auto t0 = Clock::now();
  std::vector<vpr::search::Hit> hits = index.query(frame, options);
  const auto t1 = Clock::now();
  index.add(frame);
  const auto t2 = Clock::now();
  index.train();
  const auto t3 = Clock::now();
  times.query += seconds(t0, t1);
  times.add += seconds(t1, t2);
  times.train += seconds(t2, t3);
  return hits;
}

}  // namespace vpr::bench

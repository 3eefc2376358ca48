// bench_augment: throughput of the cue augmenter (vpr::cues, paper sec. III) against the extraction
// of the same images, measured in the same run: the cost of adding cues should be negligible next to
// computing the descriptors (docs/design.md sec. 10).
//
// Data: the corridor images of tests/data (111 query + 111 reference, 160x120 JPEG), ORB-256 with
// the default options (1000 keypoints at most).
//
// 1. Extraction: Extractor::extract per decoded image, one thread (the peer), and with the JPEG
//    decoding (vpr::features::load_gray) included.
// 2. Augmenter::apply on the extracted records, one thread, for: kc:9x9 with lambda 1 and 16 in
//    append mode, kc:9x9 lambda 16 in weighted mode, label:12 from generated 8-bit PNG label maps
//    (map decoding included) and from a cue value channel, depth:8 from a channel.
//    Reported as descriptors/s, microseconds per image, and the ratio augment / extract time.
// 3. augment_stream through stream files on disk (read + augment + write), -t 1 and -t 2, against
//    copying the same set with the same reader and writer (the I/O floor).
//
// Times are the best of --runs R (default 5) repetitions, CPU time of the calling thread
// for 1 and 2, wall-clock for 3. Options: --runs R, --data DIR.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <time.h>
#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <vpr/cues/augmenter.hpp>
#include <vpr/cues/cue_spec.hpp>
#include <vpr/cues/sources.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "bench_augment: %s\n", message.c_str());
  std::exit(1);
}

double thread_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Best of `runs` timings of f with `clock`.
double best_of(int runs, const std::function<void()>& f, double (*clock)() = thread_seconds) {
  double best = 1e300;
  for (int r = 0; r < runs; ++r) {
    const double t0 = clock();
    f();
    best = std::min(best, clock() - t0);
  }
  return best;
}

struct Temp {
  fs::path path;
  Temp() {
    path = fs::temp_directory_path() / ("bench_augment_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~Temp() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

int main(int argc, char** argv) {
  int runs = 5;
  std::string data = std::string(VPR_SOURCE_DIR) + "/tests/data/corridor";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc)
      runs = std::max(1, std::atoi(argv[++i]));
    else if (a == "--data" && i + 1 < argc)
      data = argv[++i];
    else
      fail("usage: bench_augment [--runs R] [--data DIR]");
  }
  std::vector<vpr::features::ImageEntry> entries;
  for (const char* list : {"query.txt", "ref.txt"}) {
    auto l = vpr::features::read_image_list(data + "/" + list);
    entries.insert(entries.end(), l.begin(), l.end());
  }
  if (entries.empty()) fail("no images in " + data);
  vpr::features::set_opencv_threads(1);
  std::vector<cv::Mat> images;
  for (const auto& e : entries) images.push_back(vpr::features::load_gray(e.path));

  // 1. Extraction.
  const vpr::features::Extractor extractor(vpr::features::ExtractorOptions{});
  std::vector<vpr::ImageRecord> records(images.size());
  const double t_extract = best_of(runs, [&] {
    for (std::size_t i = 0; i < images.size(); ++i) records[i] = extractor.extract(images[i]);
  });
  const double t_extract_decode = best_of(runs, [&] {
    for (std::size_t i = 0; i < images.size(); ++i)
      records[i] = extractor.extract(vpr::features::load_gray(entries[i].path));
  });
  std::uint64_t descriptors = 0;
  for (std::size_t i = 0; i < records.size(); ++i) {
    records[i].id = i;
    records[i].name = entries[i].name;
    descriptors += records[i].size();
  }
  const double n_images = static_cast<double>(images.size()), n_desc = static_cast<double>(descriptors);
  std::printf("bench_augment: %zu corridor images (%dx%d), %llu ORB-256 descriptors, best of %d runs\n\n",
              images.size(), images[0].cols, images[0].rows, static_cast<unsigned long long>(descriptors), runs);
  std::printf("| step | descriptors/s | us/image | ratio to extraction |\n|---|---|---|---|\n");
  std::printf("| extraction (Extractor::extract on decoded images, 1 thread): the peer | %.3g | %.1f | 1 |\n",
              n_desc / t_extract, 1e6 * t_extract / n_images);
  std::printf("| extraction with JPEG decoding (load_gray + extract) | %.3g | %.1f | %.2f |\n",
              n_desc / t_extract_decode, 1e6 * t_extract_decode / n_images, t_extract_decode / t_extract);

  // Inputs for label/depth cues: label maps on disk (class = column / 20) and value channels.
  Temp temp;
  cv::Mat labels(images[0].rows, images[0].cols, CV_8UC1);
  for (int y = 0; y < labels.rows; ++y)
    for (int x = 0; x < labels.cols; ++x)
      labels.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x * 12 / labels.cols);
  for (const auto& e : entries) {
    const fs::path p = temp.path / e.name;
    fs::create_directories(p.parent_path());
    if (!cv::imwrite((p.parent_path() / (p.stem().string() + ".png")).string(), labels))
      fail("cannot write label maps");
  }
  vpr::Header with_values = extractor.header();
  with_values.cue_values = {"label", "depth"};
  std::vector<vpr::ImageRecord> valued = records;
  std::mt19937_64 rng(1);
  for (auto& r : valued) {
    r.cue_values.clear();
    for (std::size_t k = 0; k < r.size(); ++k) {
      r.cue_values.push_back(static_cast<float>(rng() % 12));
      r.cue_values.push_back(0.5F + 19.0F * static_cast<float>(rng() % 1000) / 1000.0F);
    }
  }

  struct Config {
    const char* label;
    std::vector<std::string> specs;
    vpr::cues::Mode mode;
    bool values;
  };
  const std::string map = "label:12,map=" + temp.path.string() + "/{dir}/{stem}.png";
  const std::vector<Config> configs = {
      {"kc:9x9 lambda 1, append", {"kc:9x9,weight=1"}, vpr::cues::Mode::append, false},
      {"kc:9x9 lambda 16, append (the paper)", {"kc:9x9,weight=16"}, vpr::cues::Mode::append, false},
      {"kc:9x9 lambda 16, weighted", {"kc:9x9,weight=16"}, vpr::cues::Mode::weighted, false},
      {"label:12 lambda 16 from PNG label maps (decoding included)",
       {map + ",weight=16"},
       vpr::cues::Mode::append,
       false},
      {"label:12 lambda 16 from a value channel", {"label:12,weight=16"}, vpr::cues::Mode::append, true},
      {"kc:9x9 + label:12 + depth:8, lambda 16, from channels",
       {"kc:9x9,weight=16", "label:12,weight=16", "depth:8,min=0.5,max=20,weight=16"},
       vpr::cues::Mode::append,
       true},
  };
  double worst_embedding = 0, label_maps = 0;
  for (const auto& c : configs) {
    vpr::cues::AugmentOptions opt;
    for (const auto& s : c.specs) opt.cues.push_back(vpr::cues::parse_cue_spec(s));
    opt.mode = c.mode;
    const auto& input = c.values ? valued : records;
    const vpr::cues::Augmenter augmenter(c.values ? with_values : extractor.header(), opt);
    std::vector<vpr::ImageRecord> copies(input.size());
    std::uint64_t sink = 0;
    // apply() takes its record by value: the copies are made outside the timed loop.
    double best = 1e300;
    for (int r = 0; r < runs; ++r) {
      copies = input;
      vpr::cues::AugmentStats stats;
      const double t0 = thread_seconds();
      for (std::size_t i = 0; i < copies.size(); ++i) {
        const vpr::ImageRecord out = augmenter.apply(std::move(copies[i]), "bench", stats);
        sink += out.size();
      }
      best = std::min(best, thread_seconds() - t0);
    }
    const double ratio = best / t_extract;
    if (c.specs[0].find("map=") == std::string::npos)
      worst_embedding = std::max(worst_embedding, ratio);
    else
      label_maps = ratio;
    std::printf("| %s | %.3g | %.1f | %.4f (1/%.0f) |\n", c.label, n_desc / best, 1e6 * best / n_images, ratio,
                1.0 / ratio);
    if (sink == 0xFFFFFFFFFFFFFFFFULL) std::printf("(sink)\n");
  }

  // What reading the label maps alone costs (open, read, PNG decoding by OpenCV).
  {
    double best = 1e300;
    for (int r = 0; r < runs; ++r) {
      const double t0 = thread_seconds();
      for (const auto& e : entries) {
        const fs::path p = temp.path / e.name;
        const auto m = vpr::cues::ImageMap::load((p.parent_path() / (p.stem().string() + ".png")).string(),
                                                 vpr::cues::MapKind::label);
        if (m.width() == 0) fail("empty map");
      }
      best = std::min(best, thread_seconds() - t0);
    }
    std::printf("| (label maps: ImageMap::load alone, 160x120 8-bit PNG) | | %.1f | %.4f |\n", 1e6 * best / n_images,
                best / t_extract);
  }

  // 3. Streaming through files: read + augment + write against read + write.
  const std::string in = (temp.path / "in.vprs").string(), out = (temp.path / "out.vprs").string();
  {
    auto writer = vpr::io::open_writer(in, vpr::io::Encoding::stream, extractor.header());
    for (const auto& r : records) writer->write(r);
    writer->finish();
  }
  const double t_copy = best_of(
      runs,
      [&] {
        auto reader = vpr::io::open_reader(in);
        auto writer = vpr::io::open_writer(out, vpr::io::Encoding::stream, reader->header());
        vpr::ImageRecord r;
        while (reader->next(r)) writer->write(r);
        writer->finish();
      },
      wall_seconds);
  std::printf("\n| stream file -> stream file | descriptors/s | us/image | ratio to extraction |\n|---|---|---|---|\n");
  std::printf("| copy (read + write, no cue) | %.3g | %.1f | %.4f |\n", n_desc / t_copy, 1e6 * t_copy / n_images,
              t_copy / t_extract);
  for (const unsigned threads : {1U, 2U}) {
    const double t = best_of(
        runs,
        [&] {
          auto reader = vpr::io::open_reader(in);
          vpr::cues::AugmentOptions opt;
          opt.cues.push_back(vpr::cues::parse_cue_spec("kc:9x9,weight=16"));
          const vpr::cues::Augmenter augmenter(reader->header(), opt);
          auto writer = vpr::io::open_writer(out, vpr::io::Encoding::stream, augmenter.header());
          vpr::cues::augment_stream(*reader, *writer, augmenter, threads);
          writer->finish();
        },
        wall_seconds);
    std::printf("| augment_stream kc:9x9 lambda 16, -t %u (wall) | %.3g | %.1f | %.4f |\n", threads, n_desc / t,
                1e6 * t / n_images, t / t_extract);
  }
  std::printf(
      "\nembedding (apply, no map decoding): at most %.4f of the extraction time (%s); with label maps "
      "%.4f, most of it OpenCV's PNG decoding\n",
      worst_embedding, worst_embedding < 0.05 ? "negligible" : "NOT negligible: more than 5%", label_maps);
  return 0;
}

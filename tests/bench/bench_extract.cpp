// bench_extract: extraction speed of vpr::features::Extractor and of the vpr-extract binary, each as
// a ratio against a peer measured in the same run (docs/descriptors.md).
//
// Datasets: ukbench_first56 (56 images, 640x480 JPEG) and corridor (111 query + 111 reference,
// 160x120 JPEG) from tests/data.
//
// 1. images/s of Extractor::extract per descriptor (default options, 1000 keypoints) on decoded
//    images, single thread, against OpenCV called directly where Debian's OpenCV has the descriptor
//    (orb, brisk, akaze: Feature2D::detectAndCompute, then the 1000 strongest by response kept);
//    BRIEF, FREAK and BinBoost are this project's own and have no OpenCV peer (FAST detection alone
//    is shown instead, the part of their time that is OpenCV's).
// 2. ORB overhead, decoding included: cv::imread(IMREAD_GRAYSCALE) + cv::ORB::create(1250)
//    ->detectAndCompute + keep the best 1000, against vpr::features::load_gray + Extractor::extract
//    on the same files. The ratio ours / direct should be below 1.10.
// 3. The whole vpr-extract binary over the corridor + ukbench lists (278 images), -t 2 against -t 1,
//    wall-clock and the child's CPU time, output to /dev/null (-O stream --no-history -q), per
//    descriptor, with glibc's default malloc and with GLIBC_TUNABLES raising its mmap and trim
//    thresholds (OpenCV's A-KAZE otherwise page-faults its scale space in again for every image).
//
// Times in 1. and 2. are the calling thread's CPU time (OpenCV's own threads set to 1), the best of
// several interleaved runs; --wall for wall-clock time. 3. is wall-clock (it measures parallelism)
// plus CPU time, best of --binary-runs. Options: --runs R (default 5), --binary-runs R (default 3),
// --mallopt (parts 1 and 2 with the tuned malloc thresholds), --skip-binary (parts 1 and 2 only),
// --binary-only (part 3 only), --wall, --data DIR.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include <malloc.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>

namespace {

namespace fs = std::filesystem;

bool g_wall = false;

[[noreturn]] void fail(const std::string& message) {
  std::fprintf(stderr, "bench_extract: %s\n", message.c_str());
  std::exit(1);
}

double now_seconds() {
  if (g_wall) return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// CPU time (user + sys) of the waited-for children so far, seconds.
double children_cpu_seconds() {
  rusage ru{};
  getrusage(RUSAGE_CHILDREN, &ru);
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

// glibc's malloc gives big blocks back to the kernel on free (mmap threshold 128 KiB, trim threshold
// 128 KiB, both adjusted dynamically); OpenCV's A-KAZE allocates tens of MB of scale space per image,
// so every image pays its page faults again. These settings keep the memory in the process.
constexpr const char* kTunables = "glibc.malloc.mmap_threshold=67108864:glibc.malloc.trim_threshold=268435456";

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Dataset {
  std::string name;
  std::vector<std::string> paths;
  std::vector<cv::Mat> gray;
};

std::vector<std::string> list_paths(const std::string& list) {
  std::vector<std::string> out;
  for (const auto& e : vpr::features::read_image_list(list)) out.push_back(e.path);
  return out;
}

// The strongest `want` keypoints by response and their descriptor rows, the simplest direct code.
std::size_t keep_best(std::vector<cv::KeyPoint>& kps, const cv::Mat& desc, std::size_t want, cv::Mat& out) {
  std::vector<int> order(kps.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return kps[static_cast<std::size_t>(a)].response > kps[static_cast<std::size_t>(b)].response;
  });
  if (order.size() > want) order.resize(want);
  out.create(static_cast<int>(order.size()), desc.cols, desc.type());
  std::vector<cv::KeyPoint> kept;
  kept.reserve(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    desc.row(order[i]).copyTo(out.row(static_cast<int>(i)));
    kept.push_back(kps[static_cast<std::size_t>(order[i])]);
  }
  kps.swap(kept);
  return kps.size();
}

cv::Ptr<cv::Feature2D> opencv_peer(const std::string& descriptor) {
  if (descriptor == "orb") return cv::ORB::create(1250);
  if (descriptor == "brisk") return cv::BRISK::create(20, 3);
  if (descriptor == "akaze") return cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, 1e-4f);
  // LDAHash against the float SIFT (detect + describe everything, keep the best 1000) it is made from.
  if (descriptor == "ldahash") return cv::SIFT::create();
  return {};
}

// Best (smallest) time of `runs` runs of each function, interleaved (a, b, a, b, ...).
std::vector<double> best_of(int runs, const std::vector<std::function<void()>>& fns) {
  std::vector<double> best(fns.size(), 1e300);
  for (int r = 0; r < runs; ++r)
    for (std::size_t i = 0; i < fns.size(); ++i) {
      const double t0 = now_seconds();
      fns[i]();
      best[i] = std::min(best[i], now_seconds() - t0);
    }
  return best;
}

std::string fmt(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 5, binary_runs = 3;
  bool skip_binary = false, binary_only = false, tuned_malloc = false;
  std::vector<std::string> only;  // --descriptors a,b,...
  std::string data = std::string(VPR_SOURCE_DIR) + "/tests/data";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::atoi(argv[++i]);
      if (runs < 1) fail("--runs must be at least 1");
    } else if (a == "--binary-runs" && i + 1 < argc) {
      binary_runs = std::atoi(argv[++i]);
      if (binary_runs < 1) fail("--binary-runs must be at least 1");
    } else if (a == "--mallopt") {
      tuned_malloc = true;
    } else if (a == "--binary-only") {
      binary_only = true;
    } else if (a == "--skip-binary") {
      skip_binary = true;
    } else if (a == "--wall") {
      g_wall = true;
    } else if (a == "--descriptors" && i + 1 < argc) {
      std::string list = argv[++i];
      for (std::size_t at = 0; at <= list.size();) {
        const std::size_t comma = std::min(list.find(',', at), list.size());
        only.push_back(list.substr(at, comma - at));
        at = comma + 1;
      }
    } else if (a == "--data" && i + 1 < argc) {
      data = argv[++i];
    } else if (a == "-h" || a == "--help") {
      std::printf(
          "usage: bench_extract [--runs R] [--binary-runs R] [--mallopt] [--skip-binary | --binary-only] [--wall]\n"
          "                     [--descriptors orb,brisk,akaze,brief,freak,ldahash,binboost] [--data DIR]\n");
      return 0;
    } else {
      fail("unknown option or missing value: '" + a + "'");
    }
  }

  if (tuned_malloc) {
    // The same as kTunables, for this process (parts 1 and 2).
    if (mallopt(M_MMAP_THRESHOLD, 64 << 20) != 1 || mallopt(M_TRIM_THRESHOLD, 256 << 20) != 1) fail("mallopt failed");
  }
  try {
    cv::setNumThreads(1);
    if (only.empty()) only = {"orb", "brisk", "akaze", "brief", "freak", "ldahash", "binboost"};
    const std::vector<std::string>& descriptors = only;

    std::vector<Dataset> sets(2);
    sets[0].name = "ukbench 640x480";
    for (int i = 0; i < 56; ++i) {
      char name[64];
      std::snprintf(name, sizeof name, "/ukbench_first56/images/ukbench%05d.jpg", i);
      sets[0].paths.push_back(data + name);
    }
    sets[1].name = "corridor 160x120";
    sets[1].paths = list_paths(data + "/corridor/query.txt");
    for (auto& p : list_paths(data + "/corridor/ref.txt")) sets[1].paths.push_back(p);
    for (auto& s : sets)
      for (const auto& p : s.paths) s.gray.push_back(vpr::features::load_gray(p));

    std::printf("# bench_extract\n\n");
    std::printf(
        "Single thread, %s time, best of %d interleaved runs; OpenCV %s with cv::setNumThreads(1); malloc %s.\n",
        g_wall ? "wall-clock" : "thread CPU", runs, CV_VERSION,
        tuned_malloc ? "tuned (mmap threshold 64 MiB, trim threshold 256 MiB)" : "glibc default");

    // 1. images/s per descriptor on decoded images.
    if (!binary_only) {
      std::printf("\n## Extractor::extract on decoded images (1000 keypoints)\n\n");
      std::printf(
          "| dataset | descriptor | keypoints/image | images/s | ms/image | OpenCV direct images/s | ours / direct "
          "time |\n");
      std::printf("|---|---|---:|---:|---:|---:|---:|\n");
      for (const auto& s : sets) {
        for (const auto& d : descriptors) {
          vpr::features::ExtractorOptions eo;
          eo.descriptor = d;
          const vpr::features::Extractor extractor(eo);
          (void)extractor.extract(s.gray.front());  // the pool's engine is made on first use
          std::size_t keypoints = 0;
          std::vector<std::function<void()>> fns;
          fns.emplace_back([&] {
            keypoints = 0;
            for (const auto& g : s.gray) keypoints += extractor.extract(g).size();
          });
          cv::Ptr<cv::Feature2D> peer = opencv_peer(d);
          cv::Ptr<cv::FastFeatureDetector> fast = cv::FastFeatureDetector::create(10, true);
          if (peer) {
            fns.emplace_back([&] {
              for (const auto& g : s.gray) {
                std::vector<cv::KeyPoint> kps;
                cv::Mat desc, kept;
                peer->detectAndCompute(g, cv::noArray(), kps, desc);
                keep_best(kps, desc, 1000, kept);
              }
            });
          } else {
            fns.emplace_back([&] {
              for (const auto& g : s.gray) {
                std::vector<cv::KeyPoint> kps;
                fast->detect(g, kps);
              }
            });
          }
          const auto t = best_of(runs, fns);
          const double n = static_cast<double>(s.gray.size());
          std::printf("| %s | %s-%u | %.0f | %.0f | %.2f | %s | %s |\n", s.name.c_str(), d.c_str(), extractor.bits(),
                      static_cast<double>(keypoints) / n, n / t[0], 1e3 * t[0] / n,
                      peer ? fmt(n / t[1], 0).c_str() : ("(FAST alone: " + fmt(n / t[1], 0) + ")").c_str(),
                      peer ? fmt(t[0] / t[1], 3).c_str() : ("(FAST share " + fmt(100 * t[1] / t[0], 0) + "%)").c_str());
        }
      }

      // 2. ORB overhead with decoding.
      std::printf(
          "\n## ORB: vpr (load_gray + Extractor::extract) against OpenCV direct (imread + ORB(1250) + best 1000)\n\n");
      std::printf(
          "| dataset | OpenCV direct images/s | ours images/s | ours / direct time | overhead | imread images/s | "
          "load_gray images/s | load_gray - imread us/image |\n");
      std::printf("|---|---:|---:|---:|---:|---:|---:|---:|\n");
      double worst = 0;
      for (const auto& s : sets) {
        vpr::features::ExtractorOptions eo;
        eo.descriptor = "orb";
        const vpr::features::Extractor extractor(eo);
        (void)extractor.extract(s.gray.front());
        cv::Ptr<cv::ORB> orb = cv::ORB::create(1250);
        std::size_t ours_kps = 0, direct_kps = 0;
        const auto t = best_of(runs, {[&] {
                                        direct_kps = 0;
                                        for (const auto& p : s.paths) {
                                          const cv::Mat g = cv::imread(p, cv::IMREAD_GRAYSCALE);
                                          std::vector<cv::KeyPoint> kps;
                                          cv::Mat desc, kept;
                                          orb->detectAndCompute(g, cv::noArray(), kps, desc);
                                          direct_kps += keep_best(kps, desc, 1000, kept);
                                        }
                                      },
                                      [&] {
                                        ours_kps = 0;
                                        for (const auto& p : s.paths)
                                          ours_kps += extractor.extract(vpr::features::load_gray(p)).size();
                                      },
                                      [&] {
                                        for (const auto& p : s.paths) (void)cv::imread(p, cv::IMREAD_GRAYSCALE);
                                      },
                                      [&] {
                                        for (const auto& p : s.paths) (void)vpr::features::load_gray(p);
                                      }});
        if (ours_kps != direct_kps)
          fail("ORB: ours kept " + std::to_string(ours_kps) + " keypoints, direct " + std::to_string(direct_kps));
        const double n = static_cast<double>(s.paths.size());
        const double ratio = t[1] / t[0];
        worst = std::max(worst, ratio);
        // Where the difference goes: decoding (load_gray's checks before cv::imread) and the rest.
        std::printf("| %s | %.0f | %.0f | %.3f | %+.1f%% | %.0f | %.0f | %+.1f |\n", s.name.c_str(), n / t[0], n / t[1],
                    ratio, 100 * (ratio - 1), n / t[2], n / t[3], 1e6 * (t[3] - t[2]) / n);
      }
      std::printf("\nTarget: overhead under 10%%: %s (worst ratio %.3f).\n", worst < 1.10 ? "met" : "NOT met", worst);
    }  // !binary_only

    // 3. The binary, -t 2 against -t 1, with glibc's default malloc and with GLIBC_TUNABLES raising the
    // mmap and trim thresholds (see --mallopt), child CPU time from getrusage(RUSAGE_CHILDREN).
    if (!skip_binary) {
      const std::string bin = VPR_EXTRACT_BIN;
      if (!fs::exists(bin)) fail(bin + ": not built");
      const fs::path dir = fs::temp_directory_path() / ("bench_extract_" + std::to_string(::getpid()));
      fs::create_directories(dir);
      const std::string ukbench_list = (dir / "ukbench.txt").string();
      {
        std::ofstream out(ukbench_list);
        for (const auto& p : sets[0].paths) out << fs::absolute(p).string() << "\n";
        if (!out) fail(ukbench_list + ": cannot write");
      }
      const std::string lists = " --list " + quote(data + "/corridor/query.txt") + " --list " +
                                quote(data + "/corridor/ref.txt") + " --list " + quote(ukbench_list);
      const std::size_t images = sets[0].paths.size() + sets[1].paths.size();
      double load_before[3] = {0, 0, 0};
      getloadavg(load_before, 3);
      std::printf("\n## vpr-extract over corridor + ukbench (%zu images), -t 2 against -t 1 (best of %d)\n\n", images,
                  binary_runs);
      std::printf(
          "Wall-clock and the child's CPU time (user + sys). malloc: `default` is glibc's; `tuned` runs with\n"
          "GLIBC_TUNABLES=%s. Load average before: %.2f.\n\n",
          kTunables, load_before[0]);
      std::printf(
          "| descriptor | malloc | -t 1 wall s | -t 2 wall s | speed-up | -t 1 CPU s | -t 2 CPU s | CPU -t 2 / -t 1 | "
          "-t 2 CPU / wall |\n");
      std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
      for (const auto& d : descriptors) {
        for (const bool tuned : {false, true}) {
          double wall[2] = {1e300, 1e300}, cpu[2] = {1e300, 1e300};
          for (int r = 0; r < binary_runs; ++r)
            for (int k = 0; k < 2; ++k) {
              const std::string cmd = std::string(tuned ? "GLIBC_TUNABLES=" + std::string(kTunables) + " " : "") +
                                      quote(bin) + " -q --no-history --progress never -O stream -o /dev/null -d " + d +
                                      " -t " + std::to_string(k + 1) + lists;
              const double c0 = children_cpu_seconds();
              const double t0 = wall_seconds();
              const int rc = std::system(cmd.c_str());
              const double elapsed = wall_seconds() - t0;
              const double used = children_cpu_seconds() - c0;
              if (rc != 0) fail("'" + cmd + "' failed with status " + std::to_string(rc));
              wall[k] = std::min(wall[k], elapsed);
              cpu[k] = std::min(cpu[k], used);
            }
          std::printf("| %s | %s | %.3f | %.3f | %.2fx | %.3f | %.3f | %.2f | %.2f |\n", d.c_str(),
                      tuned ? "tuned" : "default", wall[0], wall[1], wall[0] / wall[1], cpu[0], cpu[1], cpu[1] / cpu[0],
                      cpu[1] / wall[1]);
          std::fflush(stdout);
        }
      }
      double load_after[3] = {0, 0, 0};
      getloadavg(load_after, 3);
      std::printf(
          "\nLoad average after: %.2f on %u hardware threads. With other work running, -t 2 cannot get two\n"
          "free cores: the last column (CPU / wall of the -t 2 run) says how many it got.\n",
          load_after[0], std::thread::hardware_concurrency());
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
    return 0;
  } catch (const std::exception& e) {
    fail(e.what());
  }
}

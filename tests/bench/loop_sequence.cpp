#include "loop_sequence.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <stdexcept>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <vpr/core/number.hpp>
#include <vpr/eval/metrics.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/search/registry.hpp>

#include "bench_data.hpp"

namespace vpr::bench {

namespace {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
// ORB's detector spreads its keypoint budget over the pyramid levels, so a budget of 1.25 x the
// kept count (the extractor's default) leaves textured frames short of 1000; 4x fills them.
constexpr double kOrbBudget = 4;
constexpr int kMaxRedraws = 50;

features::ExtractorOptions orb_options(std::uint32_t max_features) {
  features::ExtractorOptions options;
  options.descriptor = "orb";
  options.max_features = max_features;
  options.orb_features = static_cast<int>(kOrbBudget * max_features);
  return options;
}

// The geometry of one frame relative to the place's photograph scaled to cover the frame.
struct Pose {
  double zoom = 1, angle = 0, dx = 0, dy = 0;  // angle in radians, shifts in frame sizes
};

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// The frame of `photo` at `pose` with every output corner's source point jittered by up to `jitter`
// frame sizes, then gain, bias, noise and blur.
cv::Mat render(const cv::Mat& photo, const Pose& pose, double jitter, int width, int height, std::mt19937_64& rng) {
  // Photo -> frame: scale to cover the frame, centre, then zoom and rotate about the centre and shift.
  const double cover = std::max(static_cast<double>(width) / photo.cols, static_cast<double>(height) / photo.rows);
  const double s = cover * pose.zoom, c = std::cos(pose.angle) * s, n = std::sin(pose.angle) * s;
  const double px = photo.cols / 2.0, py = photo.rows / 2.0;
  const double ox = width / 2.0 + pose.dx * width, oy = height / 2.0 + pose.dy * height;
  // Inverse similarity: frame point (u, v) -> photo point.
  const auto to_photo = [&](double u, double v) {
    const double a = u - ox, b = v - oy;
    const double det = c * c + n * n;
    return cv::Point2f(static_cast<float>(px + (c * a + n * b) / det), static_cast<float>(py + (-n * a + c * b) / det));
  };
  const cv::Point2f out[4] = {{0.0F, 0.0F},
                              {static_cast<float>(width), 0.0F},
                              {static_cast<float>(width), static_cast<float>(height)},
                              {0.0F, static_cast<float>(height)}};
  cv::Point2f in[4];
  const double scale_back = 1.0 / s;  // frame pixels -> photo pixels
  for (int i = 0; i < 4; ++i) {
    in[i] = to_photo(out[i].x, out[i].y);
    in[i].x += static_cast<float>(uniform(rng, -jitter, jitter) * width * scale_back);
    in[i].y += static_cast<float>(uniform(rng, -jitter, jitter) * height * scale_back);
  }
  const cv::Mat H = cv::getPerspectiveTransform(in, out);
  cv::Mat warped;
  cv::warpPerspective(photo, warped, H, cv::Size(width, height), cv::INTER_LINEAR, cv::BORDER_REFLECT101);
  const double blur = uniform(rng, 0.0, 0.8);
  if (blur > 0.4) cv::GaussianBlur(warped, warped, cv::Size(0, 0), blur);
  const double gain = uniform(rng, 0.75, 1.25), bias = uniform(rng, -20.0, 20.0), sigma = uniform(rng, 1.0, 5.0);
  cv::Mat f;
  warped.convertTo(f, CV_32F, gain, bias);
  cv::Mat noise(f.size(), CV_32F);
  cv::RNG cvrng(rng());
  cvrng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  f += noise;
  cv::Mat frame;
  f.convertTo(frame, CV_8U);  // saturating
  return frame;
}

}  // namespace

std::vector<std::string> place_photos(std::vector<std::size_t>* groups) {
  // The corridor images (160 x 120) are too small to give 1000 keypoints at 640 x 480, and so are
  // some UKBench objects on plain backgrounds: a photograph is kept if OpenCV's ORB detector finds at
  // least kTextured keypoints on it scaled to cover the frame, twice the frames' 1000, so that its
  // warped, blurred frames still hold 1000.
  constexpr int kTextured = 2000;
  const fs::path data = fs::path(VPR_SOURCE_DIR) / "tests" / "data";
  std::vector<std::string> all;
  std::vector<std::size_t> object;
  std::vector<std::string> ukbench;
  for (const auto& e : fs::directory_iterator(data / "ukbench_first56" / "images"))
    if (e.path().extension() == ".jpg") ukbench.push_back(e.path().string());
  std::sort(ukbench.begin(), ukbench.end());
  for (std::size_t i = 0; i < ukbench.size(); ++i) {
    all.push_back(ukbench[i]);
    object.push_back(i / 4);  // 4 views per object
  }
  all.push_back((data / "opencv_graf_homography" / "graf1.png").string());
  object.push_back(ukbench.size());
  const cv::Ptr<cv::ORB> orb = cv::ORB::create(2 * kTextured);
  std::vector<std::string> photos;
  if (groups != nullptr) groups->clear();
  for (std::size_t i = 0; i < all.size(); ++i) {
    const cv::Mat photo = features::load_gray(all[i]);
    const double cover = std::max(640.0 / photo.cols, 480.0 / photo.rows);
    cv::Mat scaled;
    cv::resize(photo, scaled, cv::Size(), cover, cover, cv::INTER_LINEAR);
    std::vector<cv::KeyPoint> keypoints;
    orb->detect(scaled, keypoints);
    if (keypoints.size() < static_cast<std::size_t>(kTextured)) continue;
    photos.push_back(all[i]);
    if (groups != nullptr) groups->push_back(object[i]);
  }
  return photos;
}

LoopSequence make_loop_sequence(const LoopOptions& o) {
  if (o.min_visit < 1 || o.max_visit < o.min_visit) throw std::runtime_error("loop sequence: bad visit lengths");
  std::mt19937_64 rng(o.seed);
  LoopSequence seq;
  seq.photos = place_photos(&seq.group);
  std::vector<std::size_t> fresh(seq.photos.size());
  for (std::size_t i = 0; i < fresh.size(); ++i) fresh[i] = i;
  std::shuffle(fresh.begin(), fresh.end(), rng);
  std::reverse(fresh.begin(), fresh.end());                 // popped from the back
  std::vector<std::size_t> last_end(seq.photos.size(), 0);  // one past the last frame of the last visit
  std::vector<bool> visited(seq.photos.size(), false);
  std::vector<cv::Mat> loaded(seq.photos.size());
  std::size_t visits = 0;
  std::unique_ptr<features::Extractor> extractor;
  if (o.keypoints > 0) {
    extractor = std::make_unique<features::Extractor>(orb_options(o.keypoints));
    seq.header = extractor->header();
    seq.keypoints = o.keypoints;
  }
  while (seq.frames.size() < o.frames) {
    const std::size_t at = seq.frames.size();
    std::vector<std::size_t> old;
    for (std::size_t p = 0; p < seq.photos.size(); ++p)
      if (visited[p] && at >= last_end[p] + o.revisit_gap) old.push_back(p);
    std::size_t place = 0;
    if (!old.empty() && (fresh.empty() || uniform(rng, 0, 1) < o.revisit_share)) {
      place = old[rng() % old.size()];
    } else if (!fresh.empty()) {
      place = fresh.back();
      fresh.pop_back();
    } else {
      throw std::runtime_error("loop sequence: too few photographs for the frames and the revisit gap");
    }
    if (loaded[place].empty()) loaded[place] = features::load_gray(seq.photos[place]);
    const std::size_t length =
        std::min(o.frames - at, o.min_visit + static_cast<std::size_t>(rng() % (o.max_visit - o.min_visit + 1)));
    // The visit's pose, and its drift per frame.
    Pose pose{uniform(rng, 0.9, 1.2), uniform(rng, -12.0, 12.0) * kPi / 180, uniform(rng, -0.08, 0.08),
              uniform(rng, -0.08, 0.08)};
    const Pose drift{uniform(rng, -0.03, 0.03), uniform(rng, -1.5, 1.5) * kPi / 180, uniform(rng, -0.02, 0.02),
                     uniform(rng, -0.02, 0.02)};
    for (std::size_t i = 0; i < length; ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "frames/%06zu.png", seq.names.size());
      seq.frames.push_back(render(loaded[place], pose, 0.03, o.width, o.height, rng));
      if (extractor) {
        for (int attempt = 0;; ++attempt) {
          vpr::ImageRecord r = extractor->extract(seq.frames.back());
          if (r.size() >= o.keypoints || attempt == kMaxRedraws) {
            r.id = seq.names.size();
            r.name = name;
            seq.records.push_back(std::move(r));
            break;
          }
          seq.frames.back() = render(loaded[place], pose, 0.03, o.width, o.height, rng);
          ++seq.redrawn;
        }
      }
      seq.names.emplace_back(name);
      seq.truth.place.push_back(place);
      seq.truth.object.push_back(seq.group[place]);
      seq.visit.push_back(visits);
      pose.zoom = std::clamp(pose.zoom + drift.zoom, 0.9, 1.6);
      pose.angle += drift.angle;
      pose.dx += drift.dx;
      pose.dy += drift.dy;
    }
    visited[place] = true;
    last_end[place] = seq.frames.size();
    ++visits;
  }
  return seq;
}

LoopLabel loop_label(const LoopTruth& truth, std::size_t f, std::size_t p, std::size_t min_gap) {
  if (p + min_gap > f) return LoopLabel::negative;
  if (truth.place[p] == truth.place[f]) return LoopLabel::loop;
  return truth.object[p] == truth.object[f] ? LoopLabel::junk : LoopLabel::negative;
}

vpr::eval::GroundTruth loop_ground_truth(const LoopSequence& seq, std::size_t min_gap) {
  vpr::eval::GroundTruth gt;
  for (std::size_t f = 0; f < seq.frames.size(); ++f) {
    gt.add_query(seq.names[f]);
    for (std::size_t p = 0; p < f; ++p) {
      const LoopLabel l = loop_label(seq.truth, f, p, min_gap);
      if (l != LoopLabel::negative)
        gt.add(seq.names[f], seq.names[p],
               l == LoopLabel::loop ? vpr::eval::Relevance::kGood : vpr::eval::Relevance::kJunk);
    }
  }
  return gt;
}

LoopData describe_loop_sequence(const LoopSequence& seq, std::uint32_t max_features) {
  LoopData out;
  if (!seq.records.empty() && seq.keypoints == max_features) {
    out.sequence.header = seq.header;
    out.sequence.images = seq.records;
  } else {
    const features::Extractor extractor(orb_options(max_features));
    out.sequence.header = extractor.header();
    out.sequence.images.resize(seq.frames.size());
    for (std::size_t f = 0; f < seq.frames.size(); ++f) {
      out.sequence.images[f] = extractor.extract(seq.frames[f]);
      out.sequence.images[f].id = f;
      out.sequence.images[f].name = seq.names[f];
    }
  }
  out.sequence.source = seq.truth.place;
  out.truth = seq.truth;
  return out;
}

LoopData loop_scale_sequence(const LoopOptions& options) { return describe_loop_sequence(make_loop_sequence(options)); }

LoopQuality loop_quality(const LoopTruth& truth, std::size_t min_gap,
                         const std::vector<std::vector<vpr::search::Hit>>& hits) {
  std::vector<vpr::eval::PairLabel> pairs;
  LoopQuality q;
  for (std::size_t f = 0; f < hits.size(); ++f) {
    for (std::size_t p = 0; p < f; ++p)
      if (loop_label(truth, f, p, min_gap) == LoopLabel::loop) ++q.loop_pairs;
    for (const vpr::search::Hit& h : hits[f]) {
      if (h.image + min_gap > f) throw std::runtime_error("loop quality: a hit inside the minimum gap");
      const LoopLabel l = loop_label(truth, f, h.image, min_gap);
      if (l != LoopLabel::junk) pairs.push_back({h.score, l == LoopLabel::loop});
    }
  }
  const auto curve = vpr::eval::pr_by_score(pairs, q.loop_pairs);
  q.max_f1 = vpr::eval::max_f1(curve);
  q.recall_at_full_precision = vpr::eval::recall_at_full_precision(curve);
  return q;
}

double IncrementalRun::ms_per_frame() const {
  return hits.empty() ? 0.0 : 1e3 * (query_s + add_s + train_s) / static_cast<double>(hits.size());
}

IncrementalRun run_incremental(vpr::search::Index& index, const std::vector<vpr::ImageRecord>& frames,
                               const vpr::search::QueryOptions& options, std::size_t min_gap) {
  IncrementalRun run;
  StepTimes times;
  vpr::search::QueryOptions o = options;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    o.limit = f + 1 > min_gap ? f + 1 - min_gap : 0;
    run.hits.push_back(incremental_step(index, frames[f], o, times));
  }
  run.query_s = times.query;
  run.add_s = times.add;
  run.train_s = times.train;
  return run;
}

LoopData benchmark_sequence(bool loop, std::size_t frames, std::size_t per_image) {
  if (!loop) {
    LoopData data;
    data.sequence = kitti_scale_sequence(frames, per_image, 1);
    return data;
  }
  LoopOptions lo;
  lo.frames = frames;
  return loop_scale_sequence(lo);
}

const char* describe_sequence(bool loop) {
  return loop ? "the loop sequence of real warped images (loop_sequence.hpp)"
              : "real ORB of tests/data (corridor, ukbench_first56, graffiti) with jittered copies";
}

LoopQuality report_loop_quality(const std::string& spec, const LoopData& data, const vpr::search::QueryOptions& options,
                                std::size_t min_gap) {
  auto index = vpr::search::create_index(spec, data.sequence.header);
  const IncrementalRun run = run_incremental(*index, data.sequence.images, options, min_gap);
  const LoopQuality q = loop_quality(data.truth, min_gap, run.hits);
  std::printf("  loop pairs (min gap %zu, %zu pairs): max F1 %.3f, recall at 100%% precision %.3f, %.3f ms/frame\n",
              min_gap, q.loop_pairs, q.max_f1, q.recall_at_full_precision, run.ms_per_frame());
  std::fflush(stdout);
  return q;
}

std::uint64_t count_argument(const char* program, const char* text) {
  const auto v = parse_number<std::uint64_t>(text);
  if (!v) {
    std::fprintf(stderr, "%s: '%s' is not a count\n", program, text);
    std::exit(2);
  }
  return *v;
}

}  // namespace vpr::bench

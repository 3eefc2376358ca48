#include <vpr/features/extractor.hpp>

#include <algorithm>
#include <functional>
#include <mutex>
#include <numeric>

#include <opencv2/core/version.hpp>
#include <opencv2/features2d.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/features/binboost.hpp>
#include <vpr/features/brief.hpp>
#include <vpr/features/freak.hpp>
#include <vpr/features/ldahash.hpp>

namespace vpr::features {

namespace {

constexpr const char* kDetectors[] = {"fast", "orb", "brisk", "akaze", "sift"};

// The order in which keypoints are kept: strongest first, ties broken by position and shape so that
// the same image always gives the same keypoints in the same order.
bool stronger(const cv::KeyPoint& a, const cv::KeyPoint& b) {
  if (a.response != b.response) return a.response > b.response;
  if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
  if (a.pt.x != b.pt.x) return a.pt.x < b.pt.x;
  if (a.size != b.size) return a.size < b.size;
  if (a.angle != b.angle) return a.angle < b.angle;
  return a.octave < b.octave;
}

}  // namespace

const std::vector<DescriptorKind>& descriptor_kinds() {
  using T = Param::Type;
  static const std::vector<DescriptorKind> all{
      {"orb", "orb", 256, "ORB (rotated BRIEF on oriented FAST), 256 bits", {}},
      {"brisk", "brisk", 512, "BRISK, 512 bits", {}},
      {"akaze", "akaze", 486, "A-KAZE (MLDB), 486 bits; only on A-KAZE keypoints", {}},
      {"brief",
       "fast",
       256,
       "BRIEF, 128 to 512 bits",
       {{"bits", T::choice, 0, 0, 0, false, "descriptor length in bits", {"128", "256", "512"}, "256"}}},
      {"freak", "fast", 512, "FREAK, 512 bits", {}},
      {"ldahash",
       "sift",
       128,
       "LDAHash, 128 bits learned from SIFT",
       {{"variant",
         T::choice,
         0,
         0,
         0,
         false,
         "the learned projection: lda (LDAHash) or dif (DIFHash)",
         {"lda", "dif"},
         "lda"}}},
      {"binboost", "fast", 64, "BinBoost, 64 bits learned, gradient-based", {}},
  };
  return all;
}

std::string descriptors_help() {
  std::string s = "Descriptors (-d NAME[:key=value,...]):\n";
  for (const DescriptorKind& d : descriptor_kinds()) {
    s += "  " + params_synopsis(d.name, d.params) + ": " + d.summary + " (default detector: " + d.default_detector +
         ")\n";
    s += params_help(d.params, "      ");
  }
  return s;
}

// Detector/descriptor pairs for concurrent extract() calls: taken for one call and given back.
struct EnginePool {
  struct Engine {
    cv::Ptr<cv::Feature2D> detector, descriptor;
  };
  using Lease = std::unique_ptr<Engine, std::function<void(Engine*)>>;
  std::function<Engine()> make;
  std::mutex mutex;
  std::vector<std::unique_ptr<Engine>> idle;

  Lease take() {
    std::unique_ptr<Engine> engine;
    {
      std::lock_guard lock(mutex);
      if (!idle.empty()) {
        engine = std::move(idle.back());
        idle.pop_back();
      }
    }
    if (!engine) engine = std::make_unique<Engine>(make());
    return Lease(engine.release(), [this](Engine* e) {
      std::lock_guard lock(mutex);
      idle.emplace_back(e);
    });
  }
};

Extractor::Extractor(ExtractorOptions options) : opt_(std::move(options)) {
  const std::string where = "--descriptor '" + opt_.descriptor + "'";
  const Spec spec = parse_spec(opt_.descriptor, where);
  const DescriptorKind* info = nullptr;
  for (const auto& d : descriptor_kinds())
    if (spec.name == d.name) info = &d;
  if (!info) {
    std::string known;
    for (const auto& d : descriptor_kinds()) known += (known.empty() ? "" : ", ") + d.name;
    throw UsageError("--descriptor: unknown descriptor '" + spec.name + "' (expected one of " + known + ")");
  }
  const nlohmann::json params = parse_params(spec, info->params, where);
  type_ = info->name;
  bits_ = info->bits;
  if (params.contains("bits")) bits_ = *parse_number<std::uint32_t>(params["bits"].get<std::string>());
  if (params.contains("variant")) variant_ = params["variant"].get<std::string>();
  detector_ = opt_.detector.empty() ? info->default_detector : opt_.detector;
  if (std::none_of(std::begin(kDetectors), std::end(kDetectors), [&](const char* d) { return detector_ == d; }))
    throw UsageError("--detector: unknown detector '" + detector_ + "' (expected fast, orb, brisk, akaze or sift)");
  if ((type_ == "akaze") != (detector_ == "akaze"))
    throw UsageError(
        "--detector: A-KAZE descriptors need A-KAZE keypoints (and the A-KAZE detector only pairs with them)");
  if (opt_.max_features == 0) throw UsageError("--max-features must be at least 1");
  if (opt_.fast_threshold < 1 || opt_.fast_threshold > 255) throw UsageError("--fast-threshold must be in 1..255");
  if (opt_.brisk_threshold < 1) throw UsageError("--brisk-threshold must be at least 1");
  if (!(opt_.akaze_threshold > 0)) throw UsageError("--akaze-threshold must be positive");
  if (opt_.orb_features < 0) throw UsageError("--orb-features must not be negative");
  if (opt_.orb_features == 0)
    opt_.orb_features = static_cast<int>(std::min<std::uint64_t>(opt_.max_features * 5ULL / 4, 1U << 30));

  pool_ = std::make_shared<EnginePool>();
  if (type_ == "ldahash") {
    if (variant_.empty()) variant_ = "lda";
    model_ = ldahash_model_name(ldahash_model(variant_));
    model_hash_ = hash_hex(ldahash_model(variant_).hash);
  } else if (type_ == "binboost") {
    model_ = binboost_model_name();
    model_hash_ = hash_hex(binboost_model().hash);
  }
  pool_->make = [opt = opt_, type = type_, detector = detector_, bits = bits_, variant = variant_] {
    auto make = [&](const std::string& which) -> cv::Ptr<cv::Feature2D> {
      if (which == "fast") return cv::FastFeatureDetector::create(opt.fast_threshold, true);
      if (which == "orb") return cv::ORB::create(opt.orb_features);
      if (which == "brisk") return cv::BRISK::create(opt.brisk_threshold, 3);
      if (which == "akaze")
        return cv::AKAZE::create(cv::AKAZE::DESCRIPTOR_MLDB, 0, 3, static_cast<float>(opt.akaze_threshold));
      if (which == "sift") return ldahash_sift();
      if (which == "brief") return Brief::create(static_cast<int>(bits));
      if (which == "ldahash") return LdaHash::create(variant);
      if (which == "binboost") return BinBoost::create();
      return Freak::create();
    };
    EnginePool::Engine e;
    e.detector = make(detector);
    // A-KAZE must describe in its detection pass; ORB shares its pyramid. The others describe the
    // strongest keypoints only (see extract), cheaper than describing everything detected.
    e.descriptor = type == detector && (type == "akaze" || type == "orb") ? e.detector : make(type);
    // LDAHash on SIFT keypoints: one SIFT pass detects and describes (SIFT's scale space is most of the cost).
    if (type == "ldahash" && detector == "sift") e.detector = e.descriptor;
    return e;
  };
}

nlohmann::json Extractor::parameters() const {
  nlohmann::json j = {{"descriptor", type_},
                      {"descriptor_spec", opt_.descriptor},
                      {"bits", bits_},
                      {"detector", detector_},
                      {"max_features", opt_.max_features},
                      {"selection", "strongest by response, ties by (y, x)"},
                      {"grayscale", "vpr::image (checked decode), then OpenCV imdecode IMREAD_GRAYSCALE"},
                      {"opencv", CV_VERSION}};
  if (detector_ == "fast") j["fast_threshold"] = opt_.fast_threshold;
  if (detector_ == "brisk") j["brisk_threshold"] = opt_.brisk_threshold;
  if (detector_ == "akaze") j["akaze_threshold"] = opt_.akaze_threshold;
  if (detector_ == "orb") j["orb_features"] = opt_.orb_features;
  if (detector_ == "sift")
    j["sift"] = "cv::SIFT::create() defaults (3 layers per octave, contrast 0.04, edge 10, sigma 1.6)";
  if (!model_.empty()) j["model"] = {{"name", model_}, {"fnv1a64", model_hash_}};
  return j;
}

Header Extractor::header() const {
  Header h;
  // A learned descriptor's type names its model (name and hash prefix), so that the search methods
  // (Header::same_layout) refuse to mix sets made with different models.
  h.descriptor = model_.empty() ? type_ : model_ + "." + model_hash_.substr(0, 8);
  h.descriptor_bits = bits_;
  h.base_bits = bits_;
  h.extractor = parameters();
  return h;
}

void Extractor::detect_describe(const cv::Mat& gray, std::vector<cv::KeyPoint>& kept, cv::Mat& kept_desc) const {
  if (gray.empty() || gray.type() != CV_8UC1) throw UsageError("extract: expected a non-empty 8-bit grayscale image");
  kept.clear();
  kept_desc.release();
  // OpenCV 4.6's ORB, BRISK and A-KAZE detectors fail an assertion on images too small for their
  // pyramids (ORB and A-KAZE on a side of 1 pixel, BRISK on sides up to 5). Images with a side under
  // 16 pixels give zero keypoints without calling them: measured on random images of every side
  // 1..80 (and 1..80 x 300), none of the three finds a keypoint there (ORB and A-KAZE find none on a
  // side under 64, BRISK none under 32), so only the assertion is gone. FAST and SIFT handle them.
  constexpr int kMinSide = 16;
  if ((detector_ == "orb" || detector_ == "brisk" || detector_ == "akaze") && std::min(gray.cols, gray.rows) < kMinSide)
    return;
  const auto engine = pool_->take();
  const cv::Ptr<cv::Feature2D>& detector = engine->detector;
  const cv::Ptr<cv::Feature2D>& descriptor = engine->descriptor;
  const bool one_pass = detector == descriptor;

  const std::size_t want = opt_.max_features;
  // Sorts (keypoint, row) pairs by strength and appends them to kept / kept_desc up to `want`.
  auto keep = [&](std::vector<cv::KeyPoint>& kps, const cv::Mat& desc) {
    std::vector<std::size_t> order(kps.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return stronger(kps[a], kps[b]); });
    for (std::size_t i : order) {
      if (kept.size() >= want) break;
      kept.push_back(kps[i]);
      kept_desc.push_back(desc.row(static_cast<int>(i)));
    }
  };

  if (one_pass) {
    std::vector<cv::KeyPoint> kps;
    cv::Mat desc;
    detector->detectAndCompute(gray, cv::noArray(), kps, desc);
    keep(kps, desc);
  } else {
    std::vector<cv::KeyPoint> all;
    detector->detect(gray, all);
    std::sort(all.begin(), all.end(), stronger);
    // Describe the strongest first, in batches: a keypoint the descriptor cannot describe (too
    // near the border) is dropped and the next strongest takes its place.
    std::size_t at = 0;
    while (kept.size() < want && at < all.size()) {
      // Half again as many as still wanted: one batch is nearly always enough, and each batch
      // redoes the descriptor's whole-image work (smoothing, integral image).
      const std::size_t take = std::min(all.size() - at, (want - kept.size()) * 3 / 2 + 16);
      std::vector<cv::KeyPoint> batch(all.begin() + static_cast<std::ptrdiff_t>(at),
                                      all.begin() + static_cast<std::ptrdiff_t>(at + take));
      at += take;
      cv::Mat desc;
      descriptor->compute(gray, batch, desc);
      if (!batch.empty()) keep(batch, desc);
    }
  }
}

std::vector<cv::KeyPoint> Extractor::keypoints(const cv::Mat& gray) const {
  std::vector<cv::KeyPoint> kept;
  cv::Mat kept_desc;
  detect_describe(gray, kept, kept_desc);
  return kept;
}

ImageRecord Extractor::extract(const cv::Mat& gray) const {
  std::vector<cv::KeyPoint> kept;
  cv::Mat kept_desc;
  detect_describe(gray, kept, kept_desc);

  Header h = header();
  ImageRecord r = ImageRecord::empty_for(h);
  r.width = static_cast<std::uint32_t>(gray.cols);
  r.height = static_cast<std::uint32_t>(gray.rows);
  const std::size_t nbytes = bytes_for(bits_);
  if (!kept.empty() && (kept_desc.type() != CV_8U || static_cast<std::size_t>(kept_desc.cols) < nbytes))
    throw Error("extract: " + type_ + " produced descriptors of " + std::to_string(kept_desc.cols) +
                " bytes, expected " + std::to_string(nbytes));
  r.keypoints.reserve(kept.size());
  r.descriptors.reserve(kept.size());
  std::vector<std::uint8_t> row(nbytes);
  const auto last_mask = static_cast<std::uint8_t>(bits_ % 8 == 0 ? 0xFF : (1U << (bits_ % 8)) - 1U);
  for (std::size_t i = 0; i < kept.size(); ++i) {
    const cv::KeyPoint& k = kept[i];
    r.keypoints.push_back({k.pt.x, k.pt.y, k.size, k.angle, k.response, k.octave});
    std::copy_n(kept_desc.ptr<std::uint8_t>(static_cast<int>(i)), nbytes, row.begin());
    row[nbytes - 1] &= last_mask;  // bits past the width (A-KAZE's 486 of 488) are not descriptor bits
    r.descriptors.push_back_bytes(row);
  }
  return r;
}

}  // namespace vpr::features

// Geometric verification (lib/vpr/verify): mutual matching against a naive loop, the ratio test and
// the cue bits; robust models on a synthetic plane under a known homography with planted outliers;
// the same answers whatever thread runs them; real images of a plane (graf, known homography) and
// of unrelated places; the re-ranking of a ranking whose true match is not first.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>

#include <cmath>
#include <thread>

#include <vpr/core/error.hpp>
#include <vpr/core/hamming.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/io/descriptor_io.hpp>
#include <vpr/verify/rerank.hpp>
#include <vpr/verify/verify.hpp>

#include "real_data.hpp"
#include "testdata.hpp"

using namespace vpr;
using namespace vpr::verify;

namespace {

// A homography with perspective, rotation and scale, query -> reference.
constexpr std::array<double, 9> kH{0.9, -0.2, 40, 0.15, 1.05, -20, 2e-4, -1e-4, 1};

std::array<double, 2> apply(const std::array<double, 9>& h, double x, double y) {
  const double w = h[6] * x + h[7] * y + h[8];
  return {(h[0] * x + h[1] * y + h[2]) / w, (h[3] * x + h[4] * y + h[5]) / w};
}

// Largest distance between the maps of the two homographies over a grid on the image.
double max_transfer_error(const std::array<double, 9>& a, const std::array<double, 9>& b, double w, double h) {
  double worst = 0;
  for (double x = 0; x <= w; x += w / 8)
    for (double y = 0; y <= h; y += h / 8) {
      const auto p = apply(a, x, y), q = apply(b, x, y);
      worst = std::max(worst, std::hypot(p[0] - q[0], p[1] - q[1]));
    }
  return worst;
}

Options options_for(Model model, Estimator estimator = Estimator::usac) {
  Options o;
  o.match.threshold = 25;
  o.model.model = model;
  o.model.estimator = estimator;
  o.model.inlier_px = 2.0;
  o.model.max_iterations = 1000;
  o.seed = 7;
  return o;
}

PairResult run(const test::PlanarPair& p, const Options& o) {
  const Matcher m(p.header, false);
  Matcher::Scratch s;
  return verify_pair(m, p.query, m.pack(p.query), p.reference, m.pack(p.reference), o, s);
}

}  // namespace

TEST_CASE("verify: mutual nearest neighbours equal a naive double loop, ratio test included", "[verify]") {
  test::SetShape shape;
  shape.images = 2;
  shape.max_keypoints = 60;
  shape.seed = 5;
  const DescriptorSet set = test::random_set(shape);
  const ImageRecord& a = set.images[0];
  const ImageRecord& b = set.images[1];
  const Matcher m(set.header, false);
  Matcher::Scratch s;
  for (const double ratio : {0.0, 0.9}) {
    for (const std::uint32_t t : {100U, 120U, 256U}) {
      MatchOptions mo{t, ratio, false};
      const auto got = m.match(m.pack(a), m.pack(b), mo, s);
      std::vector<Match> want;
      for (std::size_t i = 0; i < a.size(); ++i) {
        std::uint32_t best = UINT32_MAX, second = UINT32_MAX, arg = 0;
        for (std::size_t j = 0; j < b.size(); ++j) {
          const auto d = test::naive_search_distance(set.header, a, i, b, j);
          if (d < best)
            second = best, best = d, arg = static_cast<std::uint32_t>(j);
          else if (d < second)
            second = d;
        }
        std::uint32_t back = UINT32_MAX, back_arg = 0;
        for (std::size_t k = 0; k < a.size(); ++k) {
          const auto d = test::naive_search_distance(set.header, a, k, b, arg);
          if (d < back) back = d, back_arg = static_cast<std::uint32_t>(k);
        }
        if (b.size() == 0 || best > t || back_arg != i) continue;
        if (ratio > 0 && second != UINT32_MAX && !(best < ratio * second)) continue;
        want.push_back({static_cast<std::uint32_t>(i), arg, best});
      }
      REQUIRE(got.size() == want.size());
      for (std::size_t k = 0; k < got.size(); ++k) {
        CHECK(got[k].query == want[k].query);
        CHECK(got[k].reference == want[k].reference);
        CHECK(got[k].distance == want[k].distance);
      }
      if (ratio == 0 && t == 256) CHECK(got.size() > 10);
    }
  }
}

TEST_CASE("verify: cue bits are ignored unless asked for", "[verify]") {
  test::SetShape shape;
  shape.images = 2;
  shape.max_keypoints = 30;
  shape.kc_bits = 16;
  shape.kc_weight = 4;
  shape.weighted_bits = 8;
  shape.seed = 9;
  DescriptorSet set = test::random_set(shape);
  // The reference repeats the query's base bits exactly; its cue bits stay random.
  ImageRecord& a = set.images[0];
  ImageRecord b = a;
  std::mt19937_64 rng(3);
  for (std::size_t r = 0; r < b.size(); ++r)
    for (std::uint32_t bit = set.header.base_bits; bit < set.header.descriptor_bits; ++bit)
      b.descriptors.set(r, bit, (rng() & 1) != 0);
  const Matcher base(set.header, false), cued(set.header, true);
  CHECK(base.distance_bits() == 256);
  CHECK(cued.distance_bits() == set.header.augmented_bits());
  Matcher::Scratch s;
  const auto plain = base.match(base.pack(a), base.pack(b), {0, 0, false}, s);
  CHECK(plain.size() == a.size());  // every base descriptor found at distance 0
  for (const Match& m : plain) CHECK(m.query == m.reference);
  const auto with = cued.match(cued.pack(a), cued.pack(b), {0, 0, true}, s);
  CHECK(with.size() < a.size() / 2);  // the random cue bits put them apart
}

TEST_CASE("verify: a plane under a known homography, outliers planted", "[verify]") {
  test::PlanarPairShape shape;
  shape.h = kH;
  const test::PlanarPair p = test::planar_pair(shape);
  for (const Estimator est : {Estimator::usac, Estimator::ransac}) {
    CAPTURE(to_string(est));
    const PairResult r = run(p, options_for(Model::homography, est));
    // Every reappearing descriptor is matched (8 flips, threshold 25, random others ~128 away).
    CHECK(r.matches == shape.inliers + shape.outliers);
    REQUIRE(r.estimate.model);
    // The true inliers, and almost no planted outlier (one may land within 2 px by chance).
    CHECK(r.estimate.inliers >= shape.inliers - 2);
    CHECK(r.estimate.inliers <= shape.inliers + 2);
    CHECK(max_transfer_error(*r.estimate.model, kH, shape.width, shape.height) < 1.5);
    CHECK(r.score == static_cast<double>(r.estimate.inliers));
  }
  // Fundamental and affine models from the same views: the plane satisfies any F; the affine map
  // explains the middle of the image only.
  const PairResult f = run(p, options_for(Model::fundamental));
  CHECK(f.estimate.inliers >= shape.inliers - 2);
  const PairResult af = run(p, options_for(Model::affine));
  CHECK(af.estimate.inliers > 20);
  CHECK(af.estimate.inliers < shape.inliers + 5);
  // The fraction score.
  Options o = options_for(Model::homography);
  o.score = Score::fraction;
  const PairResult fr = run(p, o);
  CHECK(fr.score == Approx(static_cast<double>(fr.estimate.inliers) / static_cast<double>(p.query.size())));
}

TEST_CASE("verify: too few matches or only outliers give no model", "[verify]") {
  test::PlanarPairShape shape;
  shape.inliers = 0;
  shape.outliers = 3;
  const test::PlanarPair p = test::planar_pair(shape);
  const PairResult r = run(p, options_for(Model::homography));
  CHECK(r.matches == 3);
  CHECK(r.estimate.inliers == 0);
  CHECK(!r.estimate.model);
  shape.outliers = 200;
  const PairResult many = run(test::planar_pair(shape), options_for(Model::homography));
  CHECK(many.estimate.inliers < 15);  // random positions: a few chance agreements at most
}

TEST_CASE("verify: seeded per pair, the same on any thread and in any order", "[verify]") {
  test::PlanarPairShape shape;
  shape.h = kH;
  shape.inliers = 40;
  shape.outliers = 160;  // a hard pair, so the random draws matter
  shape.noise_px = 1.5;
  const test::PlanarPair p = test::planar_pair(shape);
  for (const Estimator est : {Estimator::usac, Estimator::ransac}) {
    const Options o = options_for(Model::homography, est);
    const PairResult first = run(p, o);
    std::vector<PairResult> other(3);
    std::vector<std::thread> pool;
    for (auto& r : other) pool.emplace_back([&] { r = run(p, o); });
    for (auto& t : pool) t.join();
    cv::theRNG().state = 12345;  // whatever state the thread's generator had before
    other.push_back(run(p, o));
    for (const PairResult& r : other) {
      CHECK(r.estimate.inliers == first.estimate.inliers);
      CHECK(r.estimate.inlier == first.estimate.inlier);
      CHECK(r.estimate.model == first.estimate.model);
    }
  }
  CHECK(pair_seed(1, "a", "bc") != pair_seed(1, "ab", "c"));
  CHECK(pair_seed(1, "a", "b") != pair_seed(2, "a", "b"));
  CHECK(pair_seed(1, "a", "b") == pair_seed(1, "a", "b"));
}

TEST_CASE("verify: option checks and names", "[verify]") {
  CHECK(parse_model("essential", "--model") == Model::essential);
  CHECK_THROWS_AS(parse_model("sim3", "--model"), UsageError);
  CHECK_THROWS_AS(parse_camera("500,500,320", "--camera"), UsageError);
  CHECK_THROWS_AS(parse_camera("0,500,320,240", "--camera"), UsageError);
  const Camera c = parse_camera("500,510,320,240", "--camera");
  CHECK(c.fy == 510);
  ModelOptions o;
  o.model = Model::essential;
  CHECK_THROWS_AS(check(o), UsageError);
  o.camera = c;
  CHECK_NOTHROW(check(o));
  o.confidence = 1;
  CHECK_THROWS_AS(check(o), UsageError);
}

TEST_CASE("verify: a degenerate camera is refused, naming the field and the range", "[verify]") {
  // A focal length of 1e-300 normalises every point past double's range: 0 inliers on every pair.
  for (const char* bad : {"1e-300,1e-300,320,240", "0.5,500,320,240", "500,2e6,320,240", "500,500,1e300,240",
                          "500,500,320,-1e7", "-500,500,320,240", "inf,500,320,240"}) {
    INFO(bad);
    CHECK_THROWS_AS(parse_camera(bad, "--camera"), UsageError);
  }
  CHECK_THROWS_WITH(parse_camera("1e-300,500,320,240", "--camera"),
                    Catch::Contains("--camera '1e-300,500,320,240': fx = 1e-300 is out of range "
                                    "[1, 1e6]"));
  CHECK_THROWS_WITH(parse_camera("500,500,320,5e6", "--camera"),
                    Catch::Contains("cy = 5000000.0 is out of range [-1e6, 1e6]"));
  CHECK_NOTHROW(parse_camera("1,1e6,-1e6,1e6", "--camera"));  // the bounds themselves
  ModelOptions o;                                             // a Camera set in code is checked as one parsed
  o.model = Model::essential;
  o.camera = Camera{1e-300, 1e-300, 0, 0};
  CHECK_THROWS_WITH(check(o), Catch::Contains("--camera: fx = 1e-300 is out of range"));
}

TEST_CASE("verify: real images, a plane under its known homography and unrelated places", "[verify][real]") {
  // graf1 -> graf3 (Mikolajczyk's sequence, H1to3p): a strong viewpoint change of a planar mural.
  const auto graf = test::orb_records("opencv_graf_homography", {"graf1.png", "graf3.png"});
  const Header header = test::orb_header();
  const Matcher m(header, false);
  Matcher::Scratch s;
  Options o = options_for(Model::homography);
  o.match.threshold = 64;
  o.model.inlier_px = 3.0;
  const PairResult r = verify_pair(m, graf[0], m.pack(graf[0]), graf[1], m.pack(graf[1]), o, s);
  const std::array<double, 9> h13{7.6285898e-01, -2.9922929e-01, 2.2567123e+02,
                                  3.3443473e-01, 1.0143901e+00,  -7.6999973e+01,
                                  3.4663091e-04, -1.4364524e-05, 1.0};
  REQUIRE(r.estimate.model);
  CHECK(r.estimate.inliers >= 30);
  // Inliers agree with the true homography.
  std::size_t agree = 0;
  const auto matches = m.match(m.pack(graf[0]), m.pack(graf[1]), o.match, s);
  for (std::size_t k = 0; k < matches.size(); ++k) {
    if (!r.estimate.inlier[k]) continue;
    const Keypoint& a = graf[0].keypoints[matches[k].query];
    const Keypoint& b = graf[1].keypoints[matches[k].reference];
    const auto t = apply(h13, a.x, a.y);
    if (std::hypot(t[0] - static_cast<double>(b.x), t[1] - static_cast<double>(b.y)) < 6) ++agree;
  }
  CHECK(agree >= r.estimate.inliers * 9 / 10);
  // A corridor image against a ukbench object: unrelated, few inliers whatever the model.
  const auto corridor = test::orb_records("corridor", {"ref/0000000.jpg"});
  const auto ukbench = test::orb_records("ukbench_first56", {"images/ukbench00000.jpg"});
  for (const Model model : {Model::homography, Model::fundamental}) {
    CAPTURE(to_string(model));
    const PairResult u =
        verify_pair(m, corridor[0], m.pack(corridor[0]), ukbench[0], m.pack(ukbench[0]), options_for(model), s);
    CHECK(u.estimate.inliers < 12);  // below DLoopDetector's acceptance (12)
  }
}

namespace {

// The references of `ranking` for query.png after rerank, "name:score" each, in output order.
std::vector<std::string> reranked(const std::string& ranking, const Sets& sets, const Request& request) {
  eval::RankingReader reader(std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, ranking, "rank.tsv"));
  RerankOptions o = rerank_options(request);
  o.pair.match.threshold = match_threshold(request, sets.matcher);
  std::vector<std::string> got;
  std::size_t rank = 0;
  const RerankStats stats = rerank(reader, sets, o, [&](const eval::QueryResult& q) {
    CHECK(q.query == "query.png");
    for (const auto& item : q.items) {
      CHECK(item.rank == rank++);
      CHECK(item.score == static_cast<double>(item.matches));  // score inliers: matches = inliers = score
      got.push_back(item.reference + ":" + (item.score > 100 ? "many" : std::to_string(item.matches)));
    }
  });
  CHECK(stats.queries == 1);
  CHECK(stats.kept == got.size());
  return got;
}

std::string ranking_of(const std::vector<std::string>& references) {
  std::string text = "# query\trank\treference\tscore\n";
  for (std::size_t k = 0; k < references.size(); ++k)
    text += "query.png\t" + std::to_string(k) + "\t" + references[k] + "\t" + std::to_string(10 - k) + "\n";
  return text;
}

}  // namespace

TEST_CASE("verify: rerank puts the true match first, drops pairs below min_inliers, ties keep order", "[verify]") {
  // The query sees true.png under a homography (200 inliers); far1 and far2 are one unrelated image
  // under two names (random descriptors, none within the threshold: 0 inliers each).
  test::PlanarPairShape shape;
  shape.h = kH;
  const test::PlanarPair p = test::planar_pair(shape);
  shape.inliers = shape.outliers = 0;
  shape.seed = 2;
  ImageRecord far = test::planar_pair(shape).reference;
  DescriptorSet q{p.header, {p.query}}, db{p.header, {}};
  for (const char* name : {"far1.png", "true.png", "far2.png"}) {
    db.images.push_back(std::string(name) == "true.png" ? p.reference : far);
    db.images.back().name = name;
  }
  test::TempDir dir;
  io::write_set(dir.file("q.vprs"), io::Encoding::stream, q);
  io::write_set(dir.file("db.vprs"), io::Encoding::stream, db);
  const Sets sets = load_sets(dir.file("q.vprs"), dir.file("db.vprs"), false);
  CHECK(sets.database().name == dir.file("db.vprs"));
  Request r;
  r.model = "homography";
  r.threshold = 25;
  r.threads = 2;
  const std::string input = ranking_of({"far1.png", "true.png", "far2.png"});
  CHECK(reranked(input, sets, r) == std::vector<std::string>{"true.png:many", "far1.png:0", "far2.png:0"});
  CHECK(reranked(ranking_of({"far2.png", "far1.png", "true.png"}), sets, r) ==
        std::vector<std::string>{"true.png:many", "far2.png:0", "far1.png:0"});
  r.top = 2;  // far2 is not verified, so not kept
  CHECK(reranked(input, sets, r) == std::vector<std::string>{"true.png:many", "far1.png:0"});
  r.top = 0;
  r.min_inliers = 50;
  CHECK(reranked(input, sets, r) == std::vector<std::string>{"true.png:many"});
  // The same set as both: read once; a reference it lacks names the ranking and the set.
  const Sets one = load_sets(dir.file("db.vprs"), dir.file("db.vprs"), false);
  CHECK(!one.other);
  CHECK_THROWS_WITH(reranked(input, one, r),
                    Catch::Contains("rank.tsv: query image 'query.png' is not in " + dir.file("db.vprs")));
  // Usage is checked before any set is read; the metadata records every option and the sets.
  r.ratio = 2;
  CHECK_THROWS_WITH(rerank_options(r), "--ratio must be in [0, 1]");
  r.ratio = 0;
  RerankOptions o = rerank_options(r);
  o.pair.match.threshold = match_threshold(r, sets.matcher);
  const nlohmann::json meta =
      rerank_meta({{"method", "bf"}}, rerank_params(o, sets), "run", ProvenanceEntry{"vpr-verify", "1", {}, "t", {}});
  CHECK(meta["verify"]["min_inliers"] == 50);
  CHECK(meta["verify"]["threshold"] == 25);
  CHECK(meta["verify"]["database"] == dir.file("db.vprs"));
  CHECK(meta["label"] == "run");
  CHECK(meta["history"].size() == 1);
  CHECK(meta["method"] == "bf");
}

// AP/mAP, recall@N, the PR schedule, the ground-truth readers (formats/metrics.md, ground-truth.md)
// and the plots (one figure model, rendered as SVG and PNG).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/eval/ground_truth.hpp>
#include <vpr/eval/metrics.hpp>
#include <vpr/eval/plot.hpp>
#include <vpr/eval/ranking.hpp>
#include <vpr/io/byte_io.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "testdata.hpp"

using namespace vpr::eval;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

static const std::string kData = std::string(VPR_SOURCE_DIR) + "/tests/data/groundtruth";
static const std::string kHead = "# query\trank\treference\tscore\tmatches\tseconds\n";

TEST_CASE("ap_oxford: hand-computed values with junk") {
  // + - + over 2 positives: (0.5)(1+1)/2 + 0 + (0.5)(0.5+2/3)/2 = 0.5 + 0.291666...
  CHECK(ap_oxford({1, 0, 1}, 2) == Approx(0.5 + 0.5 * (0.5 + 2.0 / 3.0) / 2));
  // junk before a hit does not advance the rank: same as {1, 1}
  CHECK(ap_oxford({-1, 1, -1, 1}, 2) == Approx(1.0));
  // - + over 1 positive: (0,1) -> (0,0) adds nothing, then (1, 0.5) adds 1 * (0 + 0.5) / 2
  CHECK(ap_oxford({0, 1}, 1) == Approx(0.25));
  // positive never appears
  CHECK(ap_oxford({0, 0, 0}, 3) == 0.0);
  CHECK(ap_oxford({}, 2) == 0.0);
  CHECK(ap_step({0, 1}, 1) == Approx(0.5));
  CHECK(ap_step({1, 0, 1}, 2) == Approx((1 + 2.0 / 3) / 2));
  CHECK(ap_step({1, 0, 1}, 4) == Approx((1 + 2.0 / 3) / 4));
}

TEST_CASE("evaluate: mAP, recall@N, ties, missing and unknown queries") {
  GroundTruth gt;
  gt.add("q1", "a", Relevance::kGood);
  gt.add("q1", "b", Relevance::kOk);
  gt.add("q1", "j", Relevance::kJunk);
  gt.add("q2", "c", Relevance::kGood);
  gt.add("q3", "d", Relevance::kGood);  // never ranked: AP 0
  gt.add_query("q4");                   // no positive: reported
  const auto rk = parse_ranking(kHead +
                                    "q1\t0\tj\t9\t9\t0.5\n"
                                    "q1\t1\ta\t8\t8\t0.5\n"
                                    "q1\t2\tx\t7\t7\t0.5\n"
                                    "q1\t3\tb\t7\t7\t0.5\n"
                                    "q2\t0\tz\t5\t5\t1.5\n"
                                    "q2\t1\tw\t5\t5\t1.5\n"
                                    "q4\t0\ta\t1\t1\t1\n"
                                    "qX\t0\ta\t1\t1\t1\n",
                                "r.tsv");
  const auto ev = evaluate(gt, rk, {});
  const auto& m = ev.metrics;
  const double ap1 = 0.5 * 1.0 + 0.5 * (0.5 + 2.0 / 3) / 2;  // + - + after skipping the junk
  CHECK(m["per_query"]["q1"].get<double>() == Approx(ap1));
  CHECK(m["per_query"]["q2"].get<double>() == 0.0);  // its positive never appears
  CHECK(m["per_query"]["q3"].get<double>() == 0.0);
  CHECK(m["per_query"]["q4"].is_null());
  CHECK(m["map"].get<double>() == Approx(ap1 / 3));
  CHECK(m["recall_at"]["1"].get<double>() == Approx(1.0 / 3));
  CHECK(m["precision_at"]["5"].get<double>() == Approx((2.0 / 5) / 3));
  CHECK(m["queries"]["unknown"] == 1);
  CHECK(m["queries"]["unknown_names"][0] == "qX");
  CHECK(m["queries"]["unknown_references"] == 3);  // x, z, w
  CHECK(m["queries"]["not_ranked"] == nlohmann::json::array({"q3"}));
  CHECK(m["queries"]["no_positive"] == nlohmann::json::array({"q4"}));
  CHECK(m["mean_seconds_per_image"].get<double>() == Approx((0.5 + 1.5 + 1 + 1) / 4));
  // global PR: pairs without junk: a8+ x7- b7+ z5- w5- a1- (q4); 4 positives in the gt
  REQUIRE(ev.by_score.size() == 5);
  CHECK(ev.by_score[2].taken == 3);  // the tie at score 7 is taken together
  CHECK(ev.by_score[2].recall == Approx(0.5));
  CHECK(ev.by_score[2].precision == Approx(2.0 / 3));
  CHECK(m["recall_at_100_precision"].get<double>() == Approx(0.25));
}

TEST_CASE("evaluate: an empty ranking scores 0 for every query with positives") {
  GroundTruth gt;
  gt.add("q1", "a", Relevance::kGood);
  const auto ev = evaluate(gt, parse_ranking(kHead, "empty.tsv"), {});
  CHECK(ev.metrics["map"].get<double>() == 0.0);
  CHECK(ev.metrics["max_f1"].get<double>() == 0.0);
  CHECK(ev.metrics["mean_seconds_per_image"].is_null());
}

TEST_CASE("pr_schedule: the top 1.2^k / 10^4 of the pairs") {
  // 20000 pairs, alternating positive/negative, scores descending: the schedule takes ceil(1.2^k * 2).
  std::vector<PairLabel> pairs;
  for (int i = 0; i < 20000; ++i) pairs.push_back({20000.0 - i, i % 2 == 0});
  const auto s = pr_schedule(pairs, 10000);
  REQUIRE(s.size() > 3);
  CHECK(s[0].taken == 0);
  CHECK(s[0].precision == 1.0);
  CHECK(s[1].taken == 2);  // 1.2^0 / 1e4 * 20000
  CHECK(s[2].taken == 3);  // ceil(2.4)
  CHECK(s[3].taken == 4);  // ceil(3.456); ceil(2.88) = 3 repeats and is not a new point
  CHECK(s.back().taken == 20000);
  CHECK(s.back().recall == Approx(1.0));
  // about 52 points: 1.2^k / 1e4 reaches 1 at k = 51
  CHECK(s.size() >= 45);
  CHECK(s.size() <= 53);
  // stops at recall 1: all positives first
  std::vector<PairLabel> first;
  for (int i = 0; i < 100; ++i) first.push_back({100.0 - i, i < 10});
  const auto t = pr_schedule(first, 10);
  CHECK(t.back().recall == 1.0);
  CHECK(t.back().taken == 11);  // ceil(1.2^12) = 9 < 10 <= ceil(1.2^13) = 11: the first point at recall 1
}

TEST_CASE("readers: Oxford5k lists, counted independently") {
  const auto gt = read_oxford(kData + "/oxford5k_gt", false, {"", ".jpg"});
  REQUIRE(gt.queries().size() == 55);
  std::size_t positives = 0, junk = 0;
  for (const auto& e : fs::directory_iterator(kData + "/oxford5k_gt")) {
    const auto name = e.path().filename().string();
    if (name.find("_query.txt") == std::string::npos) continue;
    const auto stem = name.substr(0, name.size() - 10);
    std::set<std::string> pos, jk;
    for (const char* k : {"_good.txt", "_ok.txt"}) {
      std::ifstream in(kData + "/oxford5k_gt/" + stem + k);
      for (std::string l; in >> l;) pos.insert(l);
    }
    std::ifstream in(kData + "/oxford5k_gt/" + stem + "_junk.txt");
    for (std::string l; in >> l;) jk.insert(l);
    for (const auto& j : jk)
      if (!pos.count(j)) ++junk;
    positives += pos.size();
  }
  CHECK(gt.total_positives() == positives);
  CHECK(gt.pairs() == positives + junk);
  CHECK(gt.has_query("all_souls_000013.jpg"));
  CHECK(*gt.label("all_souls_000013.jpg", "all_souls_000220.jpg") == Relevance::kJunk);
}

TEST_CASE("readers: KITTI 00 poses against a brute-force count") {
  KittiOptions o;
  const auto gt = read_kitti_poses(kData + "/kitti00/00.txt", o);
  CHECK(gt.queries().size() == 455);  // 4541 poses, every 10th
  CHECK(gt.queries()[1] == "000010.png");
  std::ifstream in(kData + "/kitti00/00.txt");
  std::vector<std::vector<double>> p;
  for (std::string line; std::getline(in, line);) {
    std::istringstream s(line);
    std::vector<double> v(12);
    for (auto& x : v) s >> x;
    p.push_back(v);
  }
  REQUIRE(p.size() == 4541);
  std::size_t n = 0;
  for (std::size_t q = 0; q < p.size(); q += 10)
    for (std::size_t r = 0; r + 500 <= q; r += 10) {
      const double d = std::hypot(p[q][3] - p[r][3], p[q][7] - p[r][7], p[q][11] - p[r][11]);
      double tr = 0;
      for (int i = 0; i < 12; ++i)
        if (i % 4 != 3) tr += p[q][static_cast<std::size_t>(i)] * p[r][static_cast<std::size_t>(i)];
      if (d <= 10 && std::acos(std::max(-1.0, std::min(1.0, (tr - 1) / 2))) <= 0.314) ++n;
    }
  CHECK(n > 100);  // sequence 00 has many loop closures
  CHECK(gt.total_positives() == n);
}

TEST_CASE("readers: VPR-Bench lists, groups, TSV round trip") {
  const auto gp = read_pairs(kData + "/vprbench/GardensPointWalking_gt.txt");
  CHECK(gp.queries().size() == 200);
  const auto liv = read_pairs(kData + "/vprbench/Living_gt.txt");
  CHECK(liv.queries().size() == 32);
  const auto groups = read_groups(std::string(VPR_SOURCE_DIR) + "/tests/data/ukbench_first56/groups.txt");
  CHECK(groups.queries().size() == 56);
  CHECK(groups.total_positives() == 56 * 3);
  const auto tmp = fs::temp_directory_path() / "vpr_test_eval_gt.tsv";
  { std::ofstream(tmp) << ground_truth_tsv(groups); }
  const auto back = read_ground_truth_tsv(tmp.string());
  CHECK(back.pairs() == groups.pairs());
  fs::remove(tmp);
}

TEST_CASE("malformed input fails with the file and line number") {
  const auto tmp = (fs::temp_directory_path() / "vpr_test_eval_bad.tsv").string();
  { std::ofstream(tmp) << "# c\nq\tr\tgood\nq\tr\tmaybe\n"; }
  CHECK_THROWS_WITH(read_ground_truth_tsv(tmp), Contains(tmp + ": line 3: label 'maybe'"));
  { std::ofstream(tmp) << "img 1\nimg2\n"; }
  CHECK_THROWS_WITH(read_groups(tmp), Contains(tmp + ": line 2:"));
  { std::ofstream(tmp) << "1 0 0 0 1 0 0 0 1 0 0 0\n1 0 0\n"; }
  CHECK_THROWS_WITH(read_kitti_poses(tmp, {}), Contains(tmp + ": line 2: expected 12 numbers"));
  fs::remove(tmp);
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\t0\ta\t1\t1\t0\nq\tx\tb\t1\t1\t0\n", "r.tsv"),
                    Contains("r.tsv: line 3: rank 'x'"));
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\t0\ta\t1\t1\t0\nq\t0\tb\t1\t1\t0\n", "r.tsv"),
                    Contains("r.tsv: line 3: rank 0 given twice"));
  CHECK_THROWS_WITH(parse_ranking("q\t0\ta\t1\t1\t0\n", "r.tsv"),
                    Contains("r.tsv: line 1: data before the column header"));
  const auto extra = parse_ranking(
      "#! {\"descriptor\": \"orb\"}\n# "
      "query\trank\treference\tscore\tmatches\tseconds\textra\nq\t1\tb\t1\t1\t0\tX\nq\t0\ta\t2\t1\t0\tY\n",
      "r.tsv");
  CHECK(extra.meta["descriptor"] == "orb");
  CHECK(extra.queries[0].items[0].reference == "a");
}

TEST_CASE("readers: Holidays, ZuBuD and Paris naming") {
  const auto dir = fs::temp_directory_path() / "vpr_test_eval_native";
  fs::create_directories(dir);
  { std::ofstream(dir / "perfect_result.dat") << "100000.jpg 0 100001.jpg 1 100002.jpg\n100100.jpg 0 100101.jpg\n"; }
  const auto h = read_holidays((dir / "perfect_result.dat").string(), {"jpg/", ""});
  REQUIRE(h.queries().size() == 2);
  CHECK(h.positives("jpg/100000.jpg") == 2);
  CHECK(h.label("jpg/100000.jpg", "jpg/100002.jpg") != nullptr);
  CHECK(h.label("jpg/100000.jpg", "jpg/100000.jpg") == nullptr);
  {
    std::ofstream(dir / "zubud.txt")
        << "Query\tObject\nqimg0001.JPG\tobject0001.view01.png\nqimg0002.JPG\tobject0117\n";
  }
  const auto z = read_zubud((dir / "zubud.txt").string(), 5);
  REQUIRE(z.queries().size() == 2);
  CHECK(z.positives("qimg0002.JPG") == 5);
  CHECK(z.label("qimg0002.JPG", "object0117.view05.png") != nullptr);
  { std::ofstream(dir / "zubud.txt") << "qimg0001.JPG\tthing\n"; }
  CHECK_THROWS_WITH(read_zubud((dir / "zubud.txt").string(), 5),
                    Contains("zubud.txt: line 1: 'thing' is not a ZuBuD object"));
  const auto g = dir / "paris";
  fs::create_directories(g);
  { std::ofstream(g / "defense_1_query.txt") << "paris_defense_000605 1 2 3 4\n"; }
  { std::ofstream(g / "defense_1_good.txt") << "paris_defense_000041\n"; }
  { std::ofstream(g / "defense_1_ok.txt") << "paris_general_000001\n"; }
  { std::ofstream(g / "defense_1_junk.txt") << ""; }
  const auto p = read_oxford(g.string(), true, {"", ".jpg"});
  REQUIRE(p.queries() == std::vector<std::string>{"defense/paris_defense_000605.jpg"});
  CHECK(*p.label("defense/paris_defense_000605.jpg", "general/paris_general_000001.jpg") == Relevance::kOk);
  CHECK(frame_name("image_0/%06d.png", 42) == "image_0/000042.png");
  CHECK_THROWS_AS(frame_name("frame.png", 1), vpr::UsageError);
  fs::remove_all(dir);
}

namespace {

template <class T>
std::vector<const T*> items_of(const Figure& f) {
  std::vector<const T*> out;
  for (const auto& p : f.items)
    if (const auto* t = std::get_if<T>(&p)) out.push_back(t);
  return out;
}

Figure two_curves() {
  return line_chart(
      {{"orb-bf", {{0, 1}, {0.4, 0.9}, {0.8, 0.5}, {1, 0.2}}}, {"brief-lsh", {{0, 1}, {0.3, 0.6}, {0.9, 0.3}}}},
      "Precision-recall: corridor, BF", "recall", "precision", true);
}

}  // namespace

TEST_CASE("plot: one figure model for SVG and PNG") {
  const Figure f = two_curves();
  CHECK(f.width == 720);
  CHECK(f.height == 540);
  std::set<std::string> texts;
  bool vertical_precision = false;
  for (const auto* t : items_of<TextPrim>(f)) {
    texts.insert(t->text);
    if (t->text == "precision") vertical_precision = t->vertical;
  }
  for (const char* want :
       {"Precision-recall: corridor, BF", "recall", "precision", "orb-bf", "brief-lsh", "0", "0.2", "1"})
    CHECK(texts.count(want) == 1);
  CHECK(vertical_precision);
  const auto lines = items_of<PolylinePrim>(f);
  REQUIRE(lines.size() == 2);
  CHECK(lines[0]->colour == series_colour(0));
  CHECK(lines[1]->colour == series_colour(1));
  CHECK(items_of<CirclePrim>(f).empty());  // PR curves: no markers
  // The sweep form marks every point.
  CHECK(items_of<CirclePrim>(
            line_chart({{"orb", {{0, 0.5}, {2, 0.6}, {4, 0.55}}}}, "map vs lambda", "lambda", "map", false))
            .size() == 3);

  const std::string svg = render_svg(f);
  CHECK(svg == svg_plot({{"orb-bf", {{0, 1}, {0.4, 0.9}, {0.8, 0.5}, {1, 0.2}}},
                         {"brief-lsh", {{0, 1}, {0.3, 0.6}, {0.9, 0.3}}}},
                        "Precision-recall: corridor, BF", "recall", "precision", true));
  CHECK_THAT(svg, Contains("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"720\" height=\"540\""));
  CHECK_THAT(svg, Contains(">recall</text>"));
  CHECK_THAT(svg, Contains("transform=\"rotate(-90 20 260)\">precision</text>"));
  CHECK_THAT(svg, Contains("stroke=\"#1f77b4\" points=\"80.00,50.00 "));
  CHECK_THAT(svg, Contains("stroke=\"#d62728\""));
  CHECK(render(f, PlotFormat::kSvg) == svg);
}

TEST_CASE("plot: the PNG decodes, has the figure's size and every series' colour") {
  const Figure f = two_curves();
  const auto png = render_png(f);
  REQUIRE(png.size() > 8);
  CHECK(std::string(png.begin() + 1, png.begin() + 4) == "PNG");
  const cv::Mat img = cv::imdecode(png, cv::IMREAD_COLOR);
  REQUIRE(!img.empty());
  CHECK(img.cols == 1440);  // twice the figure's 720 x 540
  CHECK(img.rows == 1080);
  CHECK(img.type() == CV_8UC3);
  auto count = [&](const Colour& c) {
    std::size_t n = 0;
    for (int y = 0; y < img.rows; ++y)
      for (int x = 0; x < img.cols; ++x) {
        const auto& p = img.at<cv::Vec3b>(y, x);
        if (p[0] == c.b && p[1] == c.g && p[2] == c.r) ++n;
      }
    return n;
  };
  const std::size_t white = count({255, 255, 255});
  const auto total = static_cast<std::size_t>(img.rows) * static_cast<std::size_t>(img.cols);
  CHECK(white < total * 98 / 100);  // not blank
  CHECK(white > total / 2);         // but mostly background
  CHECK(count({0, 0, 0}) > 500);    // frame and text
  CHECK(count(series_colour(0)) > 200);
  CHECK(count(series_colour(1)) > 200);
  CHECK(count(series_colour(2)) == 0);  // no third series
  // The title is drawn in the band above the plot, the y label left of the tick labels.
  auto dark_in = [&](int x0, int y0, int x1, int y1) {
    std::size_t n = 0;
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const auto& p = img.at<cv::Vec3b>(y, x);
        if (p[0] < 128 && p[1] < 128 && p[2] < 128) ++n;
      }
    return n;
  };
  CHECK(dark_in(160, 20, 1040, 80) > 200);  // title, centred over the plot (figure x 80..520)
  CHECK(dark_in(0, 0, 1440, 10) == 0);      // nothing at the very top
  CHECK(dark_in(10, 440, 60, 600) > 100);   // "precision", turned, about figure (20, 260)
  CHECK(dark_in(10, 100, 60, 350) == 0);    // ... and centred on the plot's height
  // Same bytes through render().
  const auto via = render(f, PlotFormat::kPng);
  CHECK(via == std::string(png.begin(), png.end()));
  CHECK(render_png(f, 1.0).size() < png.size());
}

TEST_CASE("plot: the format comes from the file name") {
  CHECK(plot_format("pr.svg") == PlotFormat::kSvg);
  CHECK(plot_format("out/pr.PNG") == PlotFormat::kPng);
  CHECK(plot_format("pr.png") == PlotFormat::kPng);
  CHECK_FALSE(plot_format("pr.pdf").has_value());
  CHECK_FALSE(plot_format("pr").has_value());
  CHECK_FALSE(plot_format("a.svg/pr").has_value());
  CHECK_FALSE(plot_format("-").has_value());
}

TEST_CASE("readers: VPR-Bench index lists become image names") {
  const auto dir = fs::temp_directory_path() / "vpr_test_eval_index";
  fs::create_directories(dir);
  { std::ofstream(dir / "q.txt") << "# queries\nquery/a.jpg\n\n  query/b.jpg  # second\nquery/c.jpg\n"; }
  { std::ofstream(dir / "r.txt") << "ref/0.jpg\nref/1.jpg\nref/2.jpg\n"; }
  { std::ofstream(dir / "gt.txt") << "# format: <query index> <relevant ref index> ...\n0 0 1\n1 2\n2\n"; }
  IndexNames lists;
  lists.query_list = (dir / "q.txt").string();
  lists.reference_list = (dir / "r.txt").string();
  lists.queries = read_index_names(lists.query_list);
  lists.references = read_index_names(lists.reference_list);
  REQUIRE(lists.queries == std::vector<std::string>{"query/a.jpg", "query/b.jpg", "query/c.jpg"});
  const auto gt = read_index_pairs((dir / "gt.txt").string(), lists);
  CHECK(gt.queries() == lists.queries);
  CHECK(gt.label("query/a.jpg", "ref/1.jpg") != nullptr);
  CHECK(gt.label("query/b.jpg", "ref/2.jpg") != nullptr);
  CHECK(gt.positives("query/c.jpg") == 0);
  CHECK(gt.total_positives() == 3);

  const std::string bad = (dir / "bad.txt").string();
  { std::ofstream(bad) << "0 0\n1 3\n"; }
  CHECK_THROWS_WITH(read_index_pairs(bad, lists), Contains(bad + ": line 2: reference index 3 is outside " +
                                                           lists.reference_list + " (3 names, 0..2)"));
  { std::ofstream(bad) << "0 0\n\n3 1\n"; }
  CHECK_THROWS_WITH(read_index_pairs(bad, lists), Contains(bad + ": line 3: query index 3 is outside"));
  { std::ofstream(bad) << "0 x1\n"; }
  CHECK_THROWS_WITH(read_index_pairs(bad, lists),
                    Contains(bad + ": line 1: reference index 'x1' is not a non-negative integer"));
  { std::ofstream(bad) << "-1 0\n"; }
  CHECK_THROWS_WITH(read_index_pairs(bad, lists), Contains(bad + ": line 1: query index '-1'"));
  { std::ofstream(bad) << "0 0\n0 1\n"; }
  CHECK_THROWS_WITH(read_index_pairs(bad, lists), Contains(bad + ": line 2: query index 0 listed twice"));
  { std::ofstream(bad) << "0 0 5\n1 1\n7 2\n"; }
  lists.drop_out_of_range = true;
  IndexStats stats;
  const auto dropped = read_index_pairs(bad, lists, &stats);
  CHECK(stats.dropped_references == 1);
  CHECK(stats.dropped_queries == 1);
  CHECK(dropped.queries().size() == 2);
  CHECK(dropped.total_positives() == 2);

  // A folder is indexed by its files in sorted order, hidden files left out.
  fs::create_directories(dir / "ref");
  for (const char* n : {"0002.jpg", "0000.jpg", ".hidden", "0001.jpg"}) std::ofstream(dir / "ref" / n) << "x";
  fs::create_directories(dir / "ref" / "sub");
  CHECK(read_index_names((dir / "ref").string()) == std::vector<std::string>{(dir / "ref/0000.jpg").string(),
                                                                             (dir / "ref/0001.jpg").string(),
                                                                             (dir / "ref/0002.jpg").string()});
  { std::ofstream(dir / "tab.txt") << "a.jpg\nb\tc.jpg\n"; }
  CHECK_THROWS_WITH(read_index_names((dir / "tab.txt").string()),
                    Contains("tab.txt: line 2: image name 'b\\tc.jpg' contains a tab"));
  CHECK_THROWS_AS(read_index_names((dir / "none.txt").string()), vpr::IoError);
  fs::remove_all(dir);
}

TEST_CASE("readers: the real GardensPointWalking list with generated name lists") {
  const std::string file = kData + "/vprbench/GardensPointWalking_gt.txt";
  // Independent count of the file: queries, positives and the largest reference index.
  std::size_t queries = 0, positives = 0, max_ref = 0;
  {
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream s(line);
      std::size_t v = 0;
      s >> v;
      ++queries;
      while (s >> v) {
        ++positives;
        max_ref = std::max(max_ref, v);
      }
    }
  }
  REQUIRE(queries == 200);
  IndexNames lists{"q.txt", "r.txt", {}, {}, false};
  char buf[32];
  for (std::size_t i = 0; i < 200; ++i) {
    std::snprintf(buf, sizeof buf, "query/Image%03zu.jpg", i);
    lists.queries.emplace_back(buf);
  }
  for (std::size_t i = 0; i <= max_ref; ++i) {
    std::snprintf(buf, sizeof buf, "ref/Image%03zu.jpg", i);
    lists.references.emplace_back(buf);
  }
  const auto gt = read_index_pairs(file, lists);
  CHECK(gt.queries().size() == queries);
  CHECK(gt.total_positives() == positives);
  CHECK(gt.queries()[5] == "query/Image005.jpg");
  CHECK(gt.label("query/Image005.jpg", "ref/Image007.jpg") != nullptr);
  CHECK(gt.label("query/Image005.jpg", "ref/Image008.jpg") == nullptr);
  // With a list one short, the last index used fails, naming the file and its line.
  lists.references.pop_back();
  CHECK_THROWS_WITH(read_index_pairs(file, lists),
                    Contains(file + ": line 202: reference index " + std::to_string(max_ref) + " is outside r.txt"));
}

// formats/ground-truth.md sec. 2 (tests/fuzz/regressions/ground_truth): names hold no CR or NUL.
TEST_CASE("ground truth: names with CR or NUL are refused naming the line", "[eval][fuzz]") {
  vpr::test::TempDir dir;
  const std::string path = dir.file("gt.tsv");
  for (const std::string& bad :
       {std::string("q\r\r\n"), std::string("q\tr\r\tgood\n"), std::string("ok\nq\tr\0x\n", 9)}) {
    vpr::test::write_file(path, bad);
    CHECK_THROWS_WITH(read_ground_truth_tsv(path),
                      (Catch::Contains("contains a line break") || Catch::Contains("contains a NUL byte")) &&
                          Catch::Contains(": line " + std::string(bad[0] == 'o' ? "2" : "1") + ": "));
  }
  vpr::test::write_file(path, "q\r\nq\tr\tgood\r\n");  // a CRLF line end is not part of the name
  CHECK(read_ground_truth_tsv(path).labels("q").size() == 1);
}

TEST_CASE("metrics document, PR series and sweep grouping", "[eval][document]") {
  GroundTruth gt;
  gt.add("q1", "a", Relevance::kGood);
  gt.add("q2", "b", Relevance::kGood);
  auto ranking = [&](const std::string& meta, const std::string& q2_ref, const std::string& path) {
    return parse_ranking("#! " + meta + "\n" + kHead + "q1\t0\ta\t9\t9\t0.5\nq2\t0\t" + q2_ref + "\t8\t8\t0.5\n", path);
  };
  // Two descriptors over lambda; "orb" at lambda 4 finds both positives, at 0 one of two.
  const auto r0 = ranking(R"({"descriptor": "orb", "lambda": 0})", "x", "runs/orb-0.tsv");
  const auto r4 = ranking(R"({"descriptor": "orb", "lambda": 4, "label": "ORB 4"})", "b", "runs/orb-4.tsv");
  const auto b2 = ranking(R"({"descriptor": "brisk", "lambda": 2})", "b", "runs/brisk-2.tsv");
  CHECK(ranking_label(r0) == "orb-0");  // the file's stem without a label
  CHECK(ranking_label(r4) == "ORB 4");
  EvalOptions opt;
  opt.at = {1};
  const Evaluation e4 = evaluate(gt, r4, opt), e0 = evaluate(gt, r0, opt), eb = evaluate(gt, b2, opt);

  const std::vector<std::pair<std::string, const Evaluation*>> named{{"ORB 4", &e4}, {"orb-0", &e0}};
  const nlohmann::json prov = {{"program", "vpr-evaluate"}};
  const auto doc = metrics_document(gt, "gt.tsv", opt, prov, named);
  CHECK(doc["format"] == "vpr-metrics");
  CHECK(doc["version"] == "1.1");
  CHECK(doc["ground_truth"] == nlohmann::json({{"path", "gt.tsv"}, {"queries", 2}, {"positives", 2}}));
  CHECK(doc["settings"]["at"] == nlohmann::json::array({1}));
  CHECK(doc["settings"]["ap_rule"] == "oxford");
  CHECK(doc["provenance"] == prov);
  REQUIRE(doc["rankings"].size() == 2);
  CHECK(doc["rankings"][0]["label"] == "ORB 4");  // in the order given
  CHECK(doc["rankings"][0]["map"].get<double>() == Approx(1.0));
  CHECK(doc["rankings"][1]["map"].get<double>() == Approx(0.5));
  // The text: a ranking object's values on their lines, what is below them (copied metadata) compact.
  const std::string text = metrics_text(doc);
  CHECK(nlohmann::json::parse(text) == doc);
  CHECK_THAT(text, Catch::Contains("\n      \"provenance\": {\n        \"descriptor\": \"orb\",\n"));
  CHECK_THAT(text, Catch::Contains("\n      \"recall_at\": {\n        \"1\": 1.0\n      },\n"));
  const auto tall = ranking(R"({"history": [{"program": "p", "details": {"a": [1, [2]]}}]})", "b", "t.tsv");
  const Evaluation et = evaluate(gt, tall, opt);
  const auto tall_text = metrics_text(metrics_document(gt, "gt.tsv", opt, prov, {{"t", &et}}));
  CHECK_THAT(tall_text, Catch::Contains("\"history\": [{\"details\":{\"a\":[1,[2]]},\"program\":\"p\"}]\n"));
  // Labels as messages show them, cut after 200 bytes.
  const auto odd = ranking(R"({"label": "a\tb\nc\\d"})", "b", "o.tsv");
  CHECK(ranking_label(odd) == "a\\tb\\nc\\\\d");
  const auto long_label = ranking("{\"label\": \"" + std::string(300, 'L') + "\"}", "b", "l.tsv");
  CHECK(ranking_label(long_label) == std::string(200, 'L') + "... (300 bytes)");

  const auto pr = pr_series(named);
  REQUIRE(pr.size() == 2);
  CHECK(pr[0].label == "ORB 4");
  REQUIRE(pr[0].points.size() == e4.by_score.size());
  CHECK(pr[0].points.back() == std::make_pair(e4.by_score.back().recall, e4.by_score.back().precision));

  CHECK(parse_sweep("lambda").param == "lambda");
  CHECK(parse_sweep("lambda").metric == "map");
  CHECK(parse_sweep("lambda:max_f1").metric == "max_f1");
  const auto series = sweep_series({&e4, &e0, &eb}, {"a", "b", "c"}, parse_sweep("lambda"));
  REQUIRE(series.size() == 2);  // one per descriptor, by the descriptor's JSON text
  CHECK(series[0].label == "brisk");
  CHECK(series[0].points == std::vector<std::pair<double, double>>{{2.0, 1.0}});
  CHECK(series[1].label == "orb");
  CHECK(series[1].points == std::vector<std::pair<double, double>>{{0.0, 0.5}, {4.0, 1.0}});  // sorted by lambda
  CHECK_THROWS_AS(sweep_series({&e4}, {"r4.tsv"}, parse_sweep("weight")), vpr::UsageError);
  CHECK_THROWS_WITH(sweep_series({&e4}, {"r4.tsv"}, parse_sweep("weight")), Contains("r4.tsv") && Contains("'weight'"));
  CHECK_THROWS_WITH(sweep_series({&e4}, {"r4.tsv"}, parse_sweep("lambda:queries")),
                    Contains("'queries' is not a numeric metric"));
}

TEST_CASE("name lines: one name per line, each ended", "[eval]") {
  CHECK(name_lines({}).empty());
  CHECK(name_lines({"a/1.jpg", "b 2.jpg"}) == "a/1.jpg\nb 2.jpg\n");
}

// formats/ranking.md sec. 2: a reference ranked twice for one query is refused (it counted its
// relevance twice: mAP 2.0, AUC 2.0 and max F1 1.33 with exit 0).
TEST_CASE("ranking: a reference repeated within a query is refused naming both lines", "[eval][ranking]") {
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\t0\tr\t2\t2\t0\nq\t1\tr\t1\t1\t0\n", "d.tsv"),
                    Contains("d.tsv: line 3: reference 'r' already ranked at line 2"));
  // The same reference under two queries is fine.
  CHECK(parse_ranking(kHead + "q\t0\tr\t2\t2\t0\np\t0\tr\t1\t1\t0\n", "d.tsv").queries.size() == 2);
  // Names go through the one validator: NUL, CR, invalid UTF-8, too long.
  CHECK_THROWS_WITH(parse_ranking(kHead + std::string("q\t0\tr\0x\t1\t1\t0\n", 14), "d.tsv"),
                    Contains("d.tsv: line 2: reference name 'r\\0x' contains a NUL byte"));
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\r\t0\tr\t1\t1\t0\n", "d.tsv"),
                    Contains("d.tsv: line 2: query name 'q\\r'"));
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\xFF\t0\tr\t1\t1\t0\n", "d.tsv"), Contains("'q\\xFF' is not valid UTF-8"));
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\t0\t" + std::string(5000, 'r') + "\t1\t1\t0\n", "d.tsv"),
                    Contains("d.tsv: line 2: reference name") && Contains("is longer than 4096 bytes"));
  // A NUL inside a number is shown, not cut.
  CHECK_THROWS_WITH(parse_ranking(kHead + std::string("q\t0\tr\t1\0zz\t1\t0\n", 15), "d.tsv"),
                    Contains("score '1\\0zz' is not a finite number"));
  // A line past 1 MiB fails naming it.
  CHECK_THROWS_WITH(parse_ranking(kHead + "q\t0\tr\t" + std::string(2 << 20, '1') + "\t1\t0\n", "d.tsv"),
                    Contains("d.tsv: line 2: the line is longer than 1048576 bytes"));
}

// formats/ranking.md 1.1: rankings written by other systems, `query rank reference score` with
// `matches` and `seconds` optional.
TEST_CASE("ranking: the four-column form of other systems, and the optional columns", "[eval][ranking]") {
  GroundTruth gt;
  gt.add("q", "a", Relevance::kGood);
  const auto four = parse_ranking("# query\trank\treference\tscore\nq\t0\ta\t0.9\nq\t1\tb\t0.5\n", "other.tsv");
  REQUIRE(four.queries.size() == 1);
  CHECK(four.queries[0].items.size() == 2);
  CHECK(four.queries[0].items[1].matches == 0);
  CHECK_FALSE(four.timed);
  const auto ev = evaluate(gt, four, {});
  CHECK(ev.metrics["map"].get<double>() == Approx(1.0));
  CHECK(ev.metrics["mean_seconds_per_image"].is_null());  // no seconds column: no time
  const std::string table = metrics_table({{"other", &ev}});  // shown as "-", not "nan"
  CHECK_THAT(table, Catch::Matchers::EndsWith("1.0000         -\n"));
  CHECK_THAT(table, !Catch::Matchers::Contains("nan"));
  // seconds without matches, in another position, with a further column
  const auto timed = parse_ranking("# query\trank\treference\tscore\tnote\tseconds\nq\t0\ta\t0.9\tx\t0.25\n", "t.tsv");
  CHECK(timed.timed);
  CHECK(timed.queries[0].seconds == 0.25);
  CHECK(evaluate(gt, timed, {}).metrics["mean_seconds_per_image"].get<double>() == Approx(0.25));
  // the six-column form reads as before
  const auto six = parse_ranking(kHead + "q\t0\ta\t3\t7\t0.5\n", "six.tsv");
  CHECK(six.timed);
  CHECK(six.queries[0].items[0].matches == 7);
  // a data line shorter than the header's columns fails
  CHECK_THROWS_WITH(parse_ranking("# query\trank\treference\tscore\tnote\tseconds\nq\t0\ta\t0.9\n", "t.tsv"),
                    Contains("t.tsv: line 2: expected 6 tab-separated columns, got 4"));
  CHECK_THROWS_WITH(parse_ranking("# query\trank\treference\nq\t0\ta\n", "t.tsv"),
                    Contains("t.tsv: line 2: data before the column header"));
}

// Every metric lies in [0, 1] for any ranking the reader accepts (seeded random rankings with random
// ground truth, junk, empty results and ties).
TEST_CASE("metrics: every value lies in [0, 1] over random rankings", "[eval][property]") {
  std::mt19937 rng(20261218);
  for (int trial = 0; trial < 300; ++trial) {
    const int images = 1 + static_cast<int>(rng() % 12), queries = 1 + static_cast<int>(rng() % 6);
    GroundTruth gt;
    for (int q = 0; q < queries; ++q) {
      const std::string qn = "q" + std::to_string(q);
      gt.add_query(qn);
      for (int r = 0; r < images; ++r)
        if (rng() % 3 == 0) gt.add(qn, "r" + std::to_string(r), static_cast<Relevance>(rng() % 3));
    }
    std::string text = kHead;
    for (int q = 0; q < queries + 1; ++q) {  // one query the ground truth does not know
      std::vector<int> refs(static_cast<std::size_t>(images) + 1);
      for (std::size_t i = 0; i < refs.size(); ++i) refs[i] = static_cast<int>(i);
      std::shuffle(refs.begin(), refs.end(), rng);
      const std::size_t n = rng() % (refs.size() + 1);
      const std::string qn = "q" + std::to_string(q);
      if (n == 0) text += qn + "\t0\t-\t\t\t0.1\n";
      for (std::size_t k = 0; k < n; ++k)
        text += qn + "\t" + std::to_string(k) + "\tr" + std::to_string(refs[k]) + "\t" + std::to_string(rng() % 5) +
                "\t1\t0.1\n";
    }
    const Ranking rk = parse_ranking(text, "random.tsv");
    const auto unit = [&](const nlohmann::json& v, const std::string& what) {
      INFO(what << " in trial " << trial << ":\n" << text);
      if (v.is_null()) return;
      REQUIRE(v.is_number());
      CHECK(v.get<double>() >= 0.0);
      CHECK(v.get<double>() <= 1.0);
    };
    for (const char* rule : {"oxford", "step"}) {
      EvalOptions opt;
      opt.ap_rule = rule;
      opt.at = {1, 2, 5};
      const Evaluation ev = evaluate(gt, rk, opt);
      for (const char* key :
           {"map", "map_oxford", "map_step", "max_f1", "max_f1_schedule", "pr_auc", "recall_at_100_precision"})
        unit(ev.metrics[key], key);
      for (const char* group : {"recall_at", "precision_at", "per_query", "per_query_step"})
        for (const auto& [k, v] : ev.metrics[group].items()) unit(v, std::string(group) + "." + k);
      for (const auto* curve : {&ev.schedule, &ev.by_score})
        for (const PrPoint& p : *curve) {
          unit(p.precision, "precision");
          unit(p.recall, "recall");
        }
    }
  }
}

TEST_CASE("ranking: read one query at a time, as it streams", "[eval][ranking]") {
  const std::string text =
      "#! {\"method\": \"bf\"}\n" + kHead +
      "q1\t1\tb\t1\t1\t0.5\nq1\t0\ta\t2\t2\t0.5\n# a comment\nq2\t0\t-\t\t\t0.25\nq3\t0\tc\t3\t3\t0\n";
  RankingReader reader(std::make_unique<vpr::io::ByteSource>(vpr::io::ByteSource::InMemory{}, text, "s.tsv"));
  CHECK(reader.meta()["method"] == "bf");
  CHECK(reader.timed());
  CHECK(reader.lines() == 0);  // nothing of the data read before the first next()
  QueryResult q;
  REQUIRE(reader.next(q));
  CHECK(q.query == "q1");
  REQUIRE(q.items.size() == 2);
  CHECK(q.items[0].reference == "a");  // sorted by rank
  CHECK(q.seconds == 0.5);
  REQUIRE(reader.next(q));
  CHECK(q.query == "q2");
  CHECK(q.items.empty());
  CHECK(q.seconds == 0.25);
  REQUIRE(reader.next(q));
  CHECK(q.query == "q3");
  CHECK(!reader.next(q));
  CHECK(reader.lines() == 4);
  // A query that comes back fails when it does, after the earlier ones were handed out.
  RankingReader back(std::make_unique<vpr::io::ByteSource>(
      vpr::io::ByteSource::InMemory{}, kHead + "q\t0\ta\t1\t1\t0\np\t0\ta\t1\t1\t0\nq\t1\tb\t1\t1\t0\n", "b.tsv"));
  REQUIRE(back.next(q));
  REQUIRE(back.next(q));
  CHECK_THROWS_WITH(back.next(q), Contains("b.tsv: line 4: the lines of query 'q' are not contiguous"));
  CHECK_THROWS_WITH(
      RankingReader(std::make_unique<vpr::io::ByteSource>(vpr::io::ByteSource::InMemory{}, "#! {}\n", "h.tsv")),
      Contains("h.tsv: no column header"));
}

// `#=` summary lines (formats/ranking.md sec. 1): after the last data line, merged, complete at the
// end; read_ranking merges them into the metadata; elsewhere they are errors, and the writer's line
// reads back.
TEST_CASE("ranking: summary lines after the data", "[eval][ranking]") {
  const auto source = [](const std::string& text) {
    return std::make_unique<vpr::io::ByteSource>(vpr::io::ByteSource::InMemory{}, text, "s.tsv");
  };
  const std::string text = "#! {\"method\": \"bf\"}\n" + kHead + "q1\t0\ta\t2\t2\t0.5\nq2\t0\t-\t\t\t0.25\n" +
                           vpr::eval::ranking_summary({{"queries_digest", "0a0b0c0d"}}) + "# a comment\n" +
                           "#= {\"more\": 1}\n";
  RankingReader reader(source(text));
  CHECK(reader.summary().empty());
  QueryResult q;
  REQUIRE(reader.next(q));
  REQUIRE(reader.next(q));
  CHECK(!reader.next(q));
  CHECK(reader.summary() == nlohmann::json({{"queries_digest", "0a0b0c0d"}, {"more", 1}}));
  CHECK(reader.meta() == nlohmann::json({{"method", "bf"}}));
  const Ranking whole = vpr::eval::parse_ranking(text, "s.tsv");
  CHECK(whole.meta == nlohmann::json({{"method", "bf"}, {"queries_digest", "0a0b0c0d"}, {"more", 1}}));
  CHECK(whole.queries.size() == 2);
  CHECK_THROWS_WITH(vpr::eval::parse_ranking(kHead + "q1\t0\ta\t2\t2\t0.5\n#= {}\nq2\t0\t-\t\t\t0.25\n", "d.tsv"),
                    Contains("d.tsv: line 4: a data line after a '#=' summary line"));
  CHECK_THROWS_WITH(vpr::eval::parse_ranking("#= {}\n" + kHead, "b.tsv"),
                    Contains("b.tsv: line 1: a '#=' summary line comes after the data lines"));
  CHECK_THROWS_WITH(vpr::eval::parse_ranking(kHead + "#= [1]\n", "a.tsv"),
                    Contains("a.tsv: line 2: summary must be a JSON object"));
  CHECK_THROWS_WITH(vpr::eval::parse_ranking(kHead + "#= {\n", "j.tsv"), Contains("summary is not valid JSON"));
  CHECK_THROWS_AS(vpr::eval::ranking_summary(nlohmann::json::array()), vpr::FormatError);
}

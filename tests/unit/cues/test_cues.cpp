// Cue embedding (paper sec. III; formats/cues.md): the paper's Fig. 3 and Fig. 4, the distance
// properties of every cue in both modes for every descriptor width, the spec parser, range errors
// and clamping, label/depth maps and column tables on generated files, the header layout when
// augmenting an augmented set, streaming with threads, and keypoint coordinates on real images.
#include <catch2/catch.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/cues/augmenter.hpp>
#include <vpr/cues/cue_spec.hpp>
#include <vpr/cues/embedding.hpp>
#include <vpr/cues/sources.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "real_data.hpp"
#include "testdata.hpp"

using namespace vpr;
using namespace vpr::cues;

namespace {

Header base_header(std::uint32_t bits, std::vector<std::string> cue_values = {}) {
  Header h;
  h.descriptor = "test";
  h.descriptor_bits = bits;
  h.base_bits = bits;
  h.cue_values = std::move(cue_values);
  return h;
}

// A record of `h` with the given keypoints, random descriptors and cue values `values` (one row of
// h.cue_values.size() per keypoint).
ImageRecord make_record(const Header& h, std::uint32_t width, std::uint32_t height, const std::vector<Keypoint>& kps,
                        std::mt19937_64& rng, const std::vector<float>& values = {},
                        const std::string& name = "img.png") {
  ImageRecord r = ImageRecord::empty_for(h);
  r.name = name;
  r.width = width;
  r.height = height;
  r.keypoints = kps;
  r.descriptors.resize(kps.size());
  for (std::size_t i = 0; i < kps.size(); ++i) test::randomize_row(r.descriptors, i, rng);
  if (h.cue_bits > 0) {
    r.cue_bits.resize(kps.size());
    for (std::size_t i = 0; i < kps.size(); ++i) test::randomize_row(r.cue_bits, i, rng);
  }
  r.cue_values = values;
  if (r.cue_values.empty()) r.cue_values.assign(kps.size() * h.cue_values.size(), 0.0F);
  validate(r, h, "make_record");
  return r;
}

Keypoint kp(float x, float y) { return Keypoint{x, y, 7.0F, -1.0F, 1.0F, 0}; }

AugmentOptions options(std::vector<std::string> specs, std::uint32_t weight = 1, Mode mode = Mode::append,
                       OutOfRange oor = OutOfRange::error) {
  AugmentOptions o;
  for (const auto& s : specs) o.cues.push_back(parse_cue_spec(s));
  o.weight = weight;
  o.mode = mode;
  o.out_of_range = oor;
  return o;
}

ImageRecord apply(const Augmenter& a, ImageRecord r, AugmentStats* stats = nullptr) {
  AugmentStats local;
  ImageRecord out = a.apply(std::move(r), "test: record 0", stats ? *stats : local);
  validate(out, a.header(), "augmented record");
  return out;
}

// Bits [begin, begin + n) of row r as "0"/"1" characters, bit begin first.
std::string bit_string(const BitMatrix& m, std::size_t r, std::size_t begin, std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += m.get(r, begin + i) ? '1' : '0';
  return s;
}

// The paper's eq. (3) for keypoint coordinates, written independently: bit i of coordinate x on an
// axis of `length` pixels and I intervals is 1 iff x/length > (i+1)/I, i.e. x*I > (i+1)*length.
std::uint32_t reference_interval(float x, std::uint32_t length, std::uint32_t intervals) {
  std::uint32_t ones = 0;
  for (std::uint32_t i = 0; i + 1 < intervals; ++i)
    if (static_cast<long double>(x) * intervals > static_cast<long double>(i + 1) * length) ++ones;
  return ones;
}

std::uint32_t reference_interval_c(double c, std::uint32_t intervals) {
  std::uint32_t ones = 0;
  for (std::uint32_t i = 0; i + 1 < intervals; ++i)
    if (c > static_cast<double>(i + 1) / static_cast<double>(intervals)) ++ones;
  return ones;
}

std::uint32_t base_distance(const ImageRecord& a, std::size_t i, const ImageRecord& b, std::size_t j,
                            std::uint32_t bits) {
  return hamming_range(a.descriptors.row(i), b.descriptors.row(j), 0, bits);
}

std::uint32_t udiff(std::uint32_t a, std::uint32_t b) { return a > b ? a - b : b - a; }

void write_text(const std::string& path, const std::string& text) { test::write_file(path, text); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// The paper's examples

TEST_CASE("paper Fig. 3: I_u=5, I_v=3, keypoint in vertical interval 2 and horizontal interval 2", "[cues][paper]") {
  // 100 x 60 pixels: horizontal intervals of 20 px, vertical ones of 20 px. (50, 50): c_u = 0.5 is
  // in horizontal interval 2 of 0..4, c_v = 0.83 in vertical interval 2 of 0..2.
  const KcTable table(5, 3, 100, 60);
  bool in_range = false;
  const auto [iu, iv] = table.locate(50.0F, 50.0F, &in_range);
  CHECK(in_range);
  CHECK(iu == 2);
  CHECK(iv == 2);
  CHECK(table.bits() == 6);

  std::mt19937_64 rng(3);
  const Header h = base_header(8);
  const Augmenter a(h, options({"kc:5x3"}));
  const ImageRecord out = apply(a, make_record(h, 100, 60, {kp(50, 50)}, rng));
  REQUIRE(a.header().descriptor_bits == 14);
  // Stored bit order (formats/cues.md sec. 3): <b_v, b_u>, each as b_0, b_1, ...
  const std::string b_v = bit_string(out.descriptors, 0, 8, 2);
  const std::string b_u = bit_string(out.descriptors, 0, 10, 4);
  CHECK(b_v == "11");
  CHECK(b_u == "1100");  // b_0 = [c > 1/5], b_1 = [c > 2/5], b_2 = [c > 3/5], b_3 = [c > 4/5]
  // The figure writes each axis string from b_{I-2} down to b_0: b_v = <1,1>, b_u = <0,0,1,1>, and
  // the composite <b_v, b_u> = <1,1,0,0,1,1>.
  const std::string fig_v(b_v.rbegin(), b_v.rend()), fig_u(b_u.rbegin(), b_u.rend());
  CHECK(fig_v == "11");
  CHECK(fig_u == "0011");
  CHECK(fig_v + fig_u == "110011");
  // Every bit follows eq. (3) with c_u = u / width, c_v = v / height.
  for (std::uint32_t i = 0; i < 2; ++i) CHECK(out.descriptors.get(0, 8 + i) == (50.0 / 60.0 > (i + 1) / 3.0));
  for (std::uint32_t i = 0; i < 4; ++i) CHECK(out.descriptors.get(0, 10 + i) == (50.0 / 100.0 > (i + 1) / 5.0));
}

TEST_CASE("paper Fig. 4: Road (class 4 of 12) is the one-hot string <0,0,0,0,1,0,0,0,0,0,0,0>", "[cues][paper]") {
  test::TempDir dir;
  // A SegNet-like label map: class 4 (Road) in the lower half, 0 (Sky) above.
  cv::Mat labels(60, 80, CV_8UC1, cv::Scalar(0));
  labels(cv::Rect(0, 30, 80, 30)).setTo(4);
  REQUIRE(cv::imwrite(dir.file("street.png"), labels));
  std::mt19937_64 rng(4);
  const Header h = base_header(256);
  const Augmenter a(h, options({"label:12,map=" + dir.path().string() + "/{stem}.png"}));
  const ImageRecord out = apply(a, make_record(h, 80, 60, {kp(40, 50), kp(10, 5)}, rng, {}, "cam/street.jpg"));
  CHECK(bit_string(out.descriptors, 0, 256, 12) == "000010000000");
  CHECK(bit_string(out.descriptors, 1, 256, 12) == "100000000000");
  REQUIRE(a.header().cue_values == std::vector<std::string>{"label"});
  CHECK(out.cue_values == std::vector<float>{4.0F, 0.0F});
  // Different labels are at distance 2, equal ones at 0.
  CHECK(hamming_range(out.descriptors.row(0), out.descriptors.row(1), 256, 268) == 2);
  CHECK(hamming_range(out.descriptors.row(0), out.descriptors.row(0), 256, 268) == 0);
}

// ---------------------------------------------------------------------------------------------
// Codes

TEST_CASE("thermometer codes follow b_i(c) = [c > (i+1)/I] and their distance is the interval distance", "[cues]") {
  for (const std::uint32_t I : {2U, 3U, 5U, 9U, 10U, 64U, 65U, 130U}) {
    std::mt19937_64 rng(I);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<double> cs = {0.0, 0.5, std::nextafter(1.0, 0.0)};
    for (std::uint32_t k = 1; k < I; ++k) {
      const double t = static_cast<double>(k) / I;  // exactly at a threshold: not above it
      cs.push_back(t);
      cs.push_back(std::nextafter(t, 1.0));
      cs.push_back(std::nextafter(t, 0.0));
    }
    for (int k = 0; k < 200; ++k) cs.push_back(u(rng));
    std::vector<std::uint64_t> a(words_for(I) + 1), b(words_for(I) + 1);
    for (const double c : cs) {
      const std::uint32_t idx = interval_index(c, I);
      REQUIRE(idx == reference_interval_c(c, I));
      std::fill(a.begin(), a.end(), ~std::uint64_t{0});
      put_thermometer(a.data(), 3, I, idx);
      for (std::uint32_t i = 0; i + 1 < I; ++i)
        REQUIRE(((a[(3 + i) / 64] >> ((3 + i) % 64)) & 1U) == (c > static_cast<double>(i + 1) / I ? 1U : 0U));
      CHECK(((a[0] & 7U) == 7U));  // bits before the offset untouched
    }
    for (int k = 0; k < 100; ++k) {
      const double c1 = u(rng), c2 = u(rng);
      std::fill(a.begin(), a.end(), 0);
      std::fill(b.begin(), b.end(), 0);
      put_thermometer(a.data(), 5, I, interval_index(c1, I));
      put_thermometer(b.data(), 5, I, interval_index(c2, I));
      CHECK(hamming_range(a.data(), b.data(), 0, 64 * a.size()) == udiff(interval_index(c1, I), interval_index(c2, I)));
    }
  }
  CHECK(interval_index(-0.5, 5) == 0);
  CHECK(interval_index(1.0, 5) == 4);
  CHECK(interval_index(7.0, 5) == 4);
}

TEST_CASE("one-hot codes and the bit operations", "[cues]") {
  std::vector<std::uint64_t> w(4, ~std::uint64_t{0});
  put_one_hot(w.data(), 60, 12, 4);
  for (std::size_t i = 60; i < 72; ++i) CHECK(((w[i / 64] >> (i % 64)) & 1U) == (i == 64 ? 1U : 0U));
  CHECK(((w[0] >> 59) & 1U) == 1U);
  CHECK(((w[1] >> 8) & 1U) == 1U);

  // copy_bits / put_copies at every offset and length across word boundaries.
  std::mt19937_64 rng(9);
  for (std::size_t bits : {1U, 5U, 63U, 64U, 65U, 130U}) {
    std::vector<std::uint64_t> src(words_for(bits));
    for (auto& s : src) s = rng();
    for (std::size_t off : {0U, 1U, 31U, 63U, 64U, 100U}) {
      std::vector<std::uint64_t> dst(words_for(off + 3 * bits) + 1);
      for (auto& d : dst) d = rng();
      const auto before = dst;
      put_copies(dst.data(), off, src.data(), bits, 3);
      for (std::size_t i = 0; i < 64 * dst.size(); ++i) {
        const bool got = (dst[i / 64] >> (i % 64)) & 1U;
        bool want = (before[i / 64] >> (i % 64)) & 1U;
        if (i >= off && i < off + 3 * bits) {
          const std::size_t s = (i - off) % bits;
          want = (src[s / 64] >> (s % 64)) & 1U;
        }
        REQUIRE(got == want);
      }
    }
  }
}

TEST_CASE("kc axis tables are exact at interval boundaries and built once per image size", "[cues]") {
  for (const auto& [length, intervals] : std::vector<std::pair<std::uint32_t, std::uint32_t>>{
           {160, 9}, {120, 9}, {100, 5}, {7, 9}, {3, 100}, {1, 2}, {641, 64}, {1241, 17}}) {
    const KcAxis axis(length, intervals);
    std::vector<float> xs = {0.0F, std::nextafter(static_cast<float>(length), 0.0F)};
    for (std::uint32_t j = 1; j < intervals; ++j) {
      const float t = static_cast<float>(static_cast<double>(j) * length / intervals);
      xs.push_back(t);
      xs.push_back(std::nextafter(t, 0.0F));
      xs.push_back(std::nextafter(t, static_cast<float>(length)));
    }
    for (std::uint32_t p = 0; p < length; ++p) {
      xs.push_back(static_cast<float>(p));
      xs.push_back(static_cast<float>(p) + 0.5F);
    }
    for (const float x : xs) {
      if (!(x >= 0.0F && x < static_cast<float>(length))) continue;
      INFO("length " << length << " intervals " << intervals << " x " << x);
      REQUIRE(axis.in_range(x));
      REQUIRE(axis.interval(x) == reference_interval(x, length, intervals));
    }
    CHECK_FALSE(axis.in_range(static_cast<float>(length)));
    CHECK_FALSE(axis.in_range(-0.25F));
    CHECK(axis.interval(static_cast<float>(length)) == intervals - 1);
    CHECK(axis.interval(-3.0F) == 0);
  }
  const KcTableCache cache(9, 9);
  const auto t1 = cache.get(160, 120);
  const auto t2 = cache.get(160, 120);
  const auto t3 = cache.get(640, 480);
  CHECK(t1.get() == t2.get());
  CHECK(t1.get() != t3.get());
  CHECK(cache.sizes() == 2);
}

// ---------------------------------------------------------------------------------------------
// Distance properties on random keypoints, for every descriptor width and both modes

TEST_CASE("Hamming(b, b') = W x Manhattan distance for kc and 2W or 0 for label, in both modes, every width",
          "[cues][property]") {
  struct Config {
    std::string kc;
    std::uint32_t U, V;
  };
  const std::vector<Config> kcs = {{"kc:9x9", 9, 9}, {"kc:5x3", 5, 3}, {"kc:1x4", 1, 4}, {"kc:40x2", 40, 2}};
  const std::vector<std::pair<std::uint32_t, std::uint32_t>> sizes = {{160, 120}, {641, 479}, {33, 17}};
  std::uint64_t checked = 0;
  for (const std::uint32_t width : {1U, 7U, 64U, 65U, 128U, 256U, 486U, 512U}) {
    for (const std::uint32_t weight : {0U, 1U, 3U, 16U}) {
      const Config& kc = kcs[(width + weight) % kcs.size()];
      const std::uint32_t classes = 2 + (width + weight) % 13;
      std::mt19937_64 rng(width * 131 + weight);
      const Header h = base_header(width, {"label"});
      // Records of several image sizes; keypoints anywhere in the image, some exactly on boundaries.
      std::vector<ImageRecord> records;
      for (std::size_t r = 0; r < 3; ++r) {
        const auto [w, ht] = sizes[r];
        std::vector<Keypoint> kps;
        std::vector<float> labels;
        std::uniform_real_distribution<float> ux(0.0F, static_cast<float>(w)), uy(0.0F, static_cast<float>(ht));
        for (int k = 0; k < 25; ++k) {
          float x = ux(rng), y = uy(rng);
          if (k % 5 == 0) x = static_cast<float>(w) * static_cast<float>(rng() % kc.U) / static_cast<float>(kc.U);
          if (k % 7 == 0) y = static_cast<float>(ht) * static_cast<float>(rng() % kc.V) / static_cast<float>(kc.V);
          x = std::min(x, std::nextafter(static_cast<float>(w), 0.0F));
          y = std::min(y, std::nextafter(static_cast<float>(ht), 0.0F));
          kps.push_back(kp(x, y));
          labels.push_back(static_cast<float>(rng() % classes));
        }
        records.push_back(make_record(h, w, ht, kps, rng, labels, "r" + std::to_string(r) + ".png"));
      }
      const std::vector<std::string> specs = {kc.kc, "label:" + std::to_string(classes)};
      const Augmenter append(h, options(specs, weight, Mode::append));
      const Augmenter weighted(h, options(specs, weight, Mode::weighted));
      REQUIRE(append.header().descriptor_bits == width + weight * ((kc.U - 1) + (kc.V - 1) + classes));
      REQUIRE(append.header().cue_bits == 0);
      REQUIRE(weighted.header().descriptor_bits == width);
      REQUIRE(weighted.header().cue_bits == (kc.U - 1) + (kc.V - 1) + classes);
      REQUIRE(append.header().augmented_bits() == weighted.header().augmented_bits());
      std::vector<ImageRecord> ra, rw;
      for (const auto& r : records) {
        ra.push_back(apply(append, r));
        rw.push_back(apply(weighted, r));
        // The base bits are untouched in both modes.
        for (std::size_t i = 0; i < r.size(); ++i) {
          REQUIRE(base_distance(r, i, ra.back(), i, width) == 0);
          REQUIRE(base_distance(r, i, rw.back(), i, width) == 0);
        }
      }
      for (std::size_t p = 0; p < records.size(); ++p)
        for (std::size_t q = 0; q < records.size(); ++q)
          for (std::size_t i = 0; i < records[p].size(); ++i)
            for (std::size_t j = 0; j < records[q].size(); ++j) {
              const ImageRecord& a = records[p];
              const ImageRecord& b = records[q];
              const std::uint32_t manhattan = udiff(reference_interval(a.keypoints[i].x, a.width, kc.U),
                                                    reference_interval(b.keypoints[j].x, b.width, kc.U)) +
                                              udiff(reference_interval(a.keypoints[i].y, a.height, kc.V),
                                                    reference_interval(b.keypoints[j].y, b.height, kc.V));
              const std::uint32_t selector = a.cue_values[i] == b.cue_values[j] ? 0 : 2;
              const std::uint64_t expected =
                  base_distance(a, i, b, j, width) + std::uint64_t{weight} * (manhattan + selector);
              // Append mode: a plain Hamming distance over the stored descriptors.
              const std::uint64_t d_append =
                  hamming_range(ra[p].descriptors.row(i), ra[q].descriptors.row(j), 0, append.header().descriptor_bits);
              // Weighted mode: d + W * d_cue from the cue bits.
              const std::uint64_t d_weighted = augmented_distance(weighted.header(), rw[p], i, rw[q], j);
              REQUIRE(d_append == expected);
              REQUIRE(d_weighted == expected);
              REQUIRE(augmented_distance(append.header(), ra[p], i, ra[q], j) == d_weighted);
              ++checked;
            }
    }
  }
  CHECK(checked > 100000);
}

TEST_CASE("depth and column cues: Hamming = W x interval distance, in both modes", "[cues][property]") {
  test::TempDir dir;
  // Per-image values: east in [0, 100) over 10 intervals, north in [-50, 50) over 4.
  std::string table = "name\teast\tnorth\n";
  const std::vector<std::pair<double, double>> gps = {{3.0, -49.0}, {55.5, 0.0}, {99.9, 12.5}, {10.0, 49.99}};
  for (std::size_t r = 0; r < gps.size(); ++r)
    table +=
        "r" + std::to_string(r) + ".png\t" + std::to_string(gps[r].first) + "\t" + std::to_string(gps[r].second) + "\n";
  write_text(dir.file("gps.tsv"), table);
  for (const std::uint32_t width : {1U, 256U, 486U, 512U}) {
    std::mt19937_64 rng(width);
    const Header h = base_header(width, {"depth"});
    std::vector<ImageRecord> records;
    std::uniform_real_distribution<float> depth(0.5F, 20.0F), coord(0.0F, 64.0F);
    for (std::size_t r = 0; r < gps.size(); ++r) {
      std::vector<Keypoint> kps;
      std::vector<float> d;
      for (int k = 0; k < 12; ++k) {
        kps.push_back(kp(coord(rng), coord(rng)));
        d.push_back(depth(rng));
      }
      records.push_back(make_record(h, 64, 64, kps, rng, d, "r" + std::to_string(r) + ".png"));
    }
    const std::vector<std::string> specs = {
        "depth:8,min=0.5,max=20,weight=3",
        "column:east+north,table=" + dir.file("gps.tsv") + ",intervals=10x4,min=0x-50,max=100x50,weight=5"};
    const Augmenter append(h, options(specs, 1, Mode::append));
    const Augmenter weighted(h, options(specs, 1, Mode::weighted));
    REQUIRE(append.header().descriptor_bits == width + 3 * 7 + 5 * (9 + 3));
    REQUIRE(weighted.header().cue_bits == 7 + 12);
    auto interval_of_depth = [](float v) { return reference_interval_c((static_cast<double>(v) - 0.5) / 19.5, 8); };
    for (std::size_t p = 0; p < records.size(); ++p)
      for (std::size_t q = 0; q < records.size(); ++q) {
        const ImageRecord a1 = apply(append, records[p]), b1 = apply(append, records[q]);
        const ImageRecord a2 = apply(weighted, records[p]), b2 = apply(weighted, records[q]);
        const std::uint32_t gps_distance =
            udiff(reference_interval_c(gps[p].first / 100.0, 10), reference_interval_c(gps[q].first / 100.0, 10)) +
            udiff(reference_interval_c((gps[p].second + 50.0) / 100.0, 4),
                  reference_interval_c((gps[q].second + 50.0) / 100.0, 4));
        for (std::size_t i = 0; i < a1.size(); ++i)
          for (std::size_t j = 0; j < b1.size(); ++j) {
            const std::uint64_t expected =
                base_distance(a1, i, b1, j, width) +
                3 * udiff(interval_of_depth(records[p].cue_values[i]), interval_of_depth(records[q].cue_values[j])) +
                5 * gps_distance;
            REQUIRE(hamming_range(a1.descriptors.row(i), b1.descriptors.row(j), 0, append.header().descriptor_bits) ==
                    expected);
            REQUIRE(augmented_distance(weighted.header(), a2, i, b2, j) == expected);
          }
      }
  }
}

// ---------------------------------------------------------------------------------------------
// The spec parser

TEST_CASE("cue specs parse into their parameters", "[cues][spec]") {
  const CueSpec kc = parse_cue_spec("kc:9x9,weight=16");
  CHECK(kc.kind == CueKind::kc);
  CHECK(kc.name == "kc");
  CHECK(kc.u_intervals == 9);
  CHECK(kc.v_intervals == 9);
  CHECK(kc.bits() == 16);  // the paper's "KC-8x8": 8 bits per axis
  CHECK(kc.weight == 16U);
  CHECK_FALSE(kc.mode.has_value());
  CHECK(kc.params() == nlohmann::json({{"u", 9}, {"v", 9}}));
  CHECK(kc.canonical(16, Mode::append) == "kc:9x9,weight=16");
  CHECK(parse_cue_spec("kc:9x9").canonical(4, Mode::weighted) == "kc:9x9,weight=4,mode=weighted");

  const CueSpec label = parse_cue_spec("label:12,map=labels/{dir}/{stem}.png,mode=weighted,name=seg");
  CHECK(label.kind == CueKind::label);
  CHECK(label.name == "seg");
  CHECK(label.classes == 12);
  CHECK(label.bits() == 12);
  CHECK(label.map == "labels/{dir}/{stem}.png");
  CHECK(label.mode == Mode::weighted);
  CHECK(label.canonical(1, Mode::append) == "label:12,map=labels/{dir}/{stem}.png,mode=weighted,name=seg,weight=1");

  const CueSpec depth = parse_cue_spec("depth:8,map=d/{stem}.png,min=0.5,max=20,scale=0.001");
  CHECK(depth.bits() == 7);
  CHECK(depth.min == std::vector<double>{0.5});
  CHECK(depth.max == std::vector<double>{20});
  CHECK(depth.scale == Approx(0.001));

  const CueSpec column =
      parse_cue_spec("column:east+north+heading,table=gps.csv,intervals=10x10x8,min=-5x-5x0,max=5x5x360");
  CHECK(column.columns == std::vector<std::string>{"east", "north", "heading"});
  CHECK(column.intervals == std::vector<std::uint32_t>{10, 10, 8});
  CHECK(column.min == std::vector<double>{-5, -5, 0});
  CHECK(column.bits() == 9 + 9 + 7);
  CHECK(column.key == "{path}");
  const CueSpec broadcast = parse_cue_spec("column:a+b,table=t.tsv,intervals=4,min=0,max=1,key={name}");
  CHECK(broadcast.intervals == std::vector<std::uint32_t>{4, 4});
  CHECK(broadcast.max == std::vector<double>{1, 1});
  CHECK(broadcast.key == "{name}");
}

TEST_CASE("bad cue specs are usage errors that say what is wrong", "[cues][spec]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "empty cue spec"},
      {"kc", "kc needs the interval counts UxV"},
      {"kc:9", "expected UxV"},
      {"kc:9x9x9", "expected UxV"},
      {"kc:0x9", "kc: UxV 0x9: '0' must be in [1, 65536]"},
      {"kc:1x1", "no bits"},
      {"kc:ax9", "kc: UxV ax9: 'a' is not a number"},
      {"kc:9x9,weight=-1", "kc: weight=-1: must not be negative"},
      {"kc:9x9,weight=1.5", "kc: weight=1.5: is not an integer"},
      {"kc:9x9,weight", "'weight' is not key=value"},
      {"kc:9x9,weight=2,weight=3", "'weight' is given twice"},
      {"kc:9x9,weight=1048577", "kc: weight=1048577: must be in [0, 1048576]"},
      {"kc:9x9,weight=010x", "kc: weight=010x: is not a number"},
      {"column:a+b,table=t.tsv,intervals=4x0,min=0,max=1", "column: intervals=4x0: '0' must be in [1, 65536]"},
      {"column:a,table=t.tsv,intervals=4,min=0,max=nan", "column: max=nan: 'nan' is not a finite number"},
      {"kc:9x9,map=x.png", "kc: unknown parameter 'map' (its parameters are weight, mode, name)"},
      {"kc:9x9,mode=fast", "kc: mode=fast: is not one of append, weighted"},
      {"kc:9x9,name=a b", "name 'a b'"},
      {"surf:3", "unknown cue 'surf' (expected kc, label, depth or column)"},
      {"label", "label needs the number of classes N"},
      {"label:1,map=x.png", "label: N 1: must be in [2, 65536]"},
      {"label:12,map=", "map= needs a path pattern"},
      {"label:12,map=x/{base}.png", "unknown placeholder '{base}'"},
      {"label:12,map=x/{stem.png", "'{' without '}'"},
      {"label:12,map=x.png,values=label", "give map= or values=, not both"},
      {"depth:8,values=a b,min=0,max=1", "values 'a b'"},
      {"depth:8,map=d.png,max=3", "depth needs min="},
      {"depth:8,map=d.png,min=3", "depth needs max="},
      {"depth:8,map=d.png,min=3,max=3", "min must be less than max"},
      {"depth:8,map=d.png,min=0,max=inf", "is not a finite number"},
      {"depth:1,map=d.png,min=0,max=1", "depth: I 1: must be in [2, 65536]"},
      {"depth:8,map=d.png,min=0,max=1,scale=0", "depth: scale=0: must be positive"},
      {"column:east,intervals=4,min=0,max=1", "column needs table="},
      {"column:east,table=t.tsv,min=0,max=1", "column needs intervals="},
      {"column:east+north,table=t.tsv,intervals=4x4x4,min=0,max=1", "3 values for 2 columns"},
      {"column:east+east,table=t.tsv,intervals=4,min=0,max=1", "column 'east' is named twice"},
      {"column:east+,table=t.tsv,intervals=4,min=0,max=1", "empty column name"},
      {"column:east,table=t.tsv,intervals=1,min=0,max=1", "no bits"},
      {"column:east,table=t.tsv,intervals=4,min=0,max=1,scale=2", "column: unknown parameter 'scale'"},
  };
  for (const auto& [spec, message] : cases) {
    INFO("spec '" << spec << "'");
    CHECK_THROWS_AS(parse_cue_spec(spec), UsageError);
    CHECK_THROWS_WITH(parse_cue_spec(spec), Catch::Contains(message) && Catch::Contains("--cue '" + spec + "'"));
  }
}

// ---------------------------------------------------------------------------------------------
// Range errors and clamping

TEST_CASE("values out of range are errors naming the image and keypoint, or clamped and counted", "[cues][range]") {
  std::mt19937_64 rng(11);
  const Header h = base_header(64, {"label", "depth"});
  // kc: keypoint 1 at x = width (outside), keypoint 2 at y < 0.
  const ImageRecord r = make_record(h, 160, 120, {kp(10, 10), kp(160.0F, 5), kp(20, -0.5F)}, rng,
                                    {1, 2, 3, 7, 11, 0.25F}, "query/0000007.jpg");
  {
    const Augmenter a(h, options({"kc:9x9"}));
    AugmentStats stats;
    CHECK_THROWS_AS(a.apply(r, "db.vprs: record 7", stats), FormatError);
    CHECK_THROWS_WITH(a.apply(r, "db.vprs: record 7", stats),
                      Catch::Contains("db.vprs: record 7 (image 'query/0000007.jpg'): keypoint 1 (x=160, y=5): kc: "
                                      "outside the image [0, 160) x [0, 120)"));
    const Augmenter c(h, options({"kc:9x9"}, 2, Mode::append, OutOfRange::clamp));
    const ImageRecord out = apply(c, r, &stats);
    CHECK(stats.clamped == std::vector<std::uint64_t>{2});
    CHECK(bit_string(out.descriptors, 1, 64, 16) == bit_string(out.descriptors, 1, 80, 16));  // 2 copies
    CHECK(bit_string(out.descriptors, 1, 64, 8) == "00000000");  // v: y = 5 is in interval 0
    CHECK(bit_string(out.descriptors, 1, 72, 8) == "11111111");  // u: clamped to the last interval
    CHECK(bit_string(out.descriptors, 2, 64, 8) == "00000000");  // v: clamped to interval 0
  }
  {
    // label from the input's "label" channel: 1, 3, 11 with N = 10: keypoint 2 is out of range.
    const Augmenter a(h, options({"label:10"}));
    AugmentStats stats;
    CHECK_THROWS_WITH(
        a.apply(r, "db.vprs: record 7", stats),
        Catch::Contains("(image 'query/0000007.jpg'): keypoint 2 (x=20, y=-0.5): label: label 11 is not below 10"));
    const Augmenter c(h, options({"label:10"}, 1, Mode::weighted, OutOfRange::clamp));
    const ImageRecord out = apply(c, r, &stats);
    CHECK(stats.clamped == std::vector<std::uint64_t>{1});
    CHECK(bit_string(out.cue_bits, 2, 0, 10) == "0000000001");
    CHECK(bit_string(out.cue_bits, 0, 0, 10) == "0100000000");
    CHECK(out.cue_values == r.cue_values);  // an input channel is left as it was
  }
  {
    // depth from the input's channel (2, 7, 0.25) over [0.5, 8): keypoint 2 is below the range.
    const Augmenter a(h, options({"depth:4,min=0.5,max=8"}));
    AugmentStats stats;
    CHECK_THROWS_WITH(a.apply(r, "f: record 0", stats),
                      Catch::Contains("keypoint 2 (x=20, y=-0.5): depth: depth 0.25 is outside [0.5, 8)"));
    const Augmenter c(h, options({"depth:4,min=0.5,max=8"}, 1, Mode::append, OutOfRange::clamp));
    const ImageRecord out = apply(c, r, &stats);
    CHECK(stats.clamped == std::vector<std::uint64_t>{1});
    CHECK(bit_string(out.descriptors, 2, 64, 3) == "000");
    CHECK(bit_string(out.descriptors, 0, 64, 3) == "000");  // 2 -> c = 0.2: interval 0
    CHECK(bit_string(out.descriptors, 1, 64, 3) == "111");  // 7 -> c = 0.87: interval 3
  }
  {
    // A label channel value that is not a whole number is malformed, clamping or not.
    Header h2 = base_header(8, {"label"});
    const ImageRecord bad = make_record(h2, 10, 10, {kp(1, 1)}, rng, {2.5F});
    const Augmenter c(h2, options({"label:4"}, 1, Mode::append, OutOfRange::clamp));
    AugmentStats stats;
    CHECK_THROWS_WITH(c.apply(bad, "f: record 0", stats), Catch::Contains("label 2.5 is not a whole number"));
  }
  {
    // kc needs the image size.
    const ImageRecord no_size = make_record(h, 0, 0, {}, rng);
    const Augmenter c(h, options({"kc:9x9"}, 1, Mode::append, OutOfRange::clamp));
    AugmentStats stats;
    CHECK_THROWS_WITH(c.apply(no_size, "f: record 0", stats), Catch::Contains("no image size (0x0)"));
  }
}

// ---------------------------------------------------------------------------------------------
// Sources

TEST_CASE("path patterns derive map paths from image names", "[cues][sources]") {
  const PathPattern p("labels/{dir}/{stem}.png");
  CHECK(p.expand("query/0000007.jpg") == "labels/query/0000007.png");
  CHECK(p.expand("0000007.jpg") == "labels/./0000007.png");
  CHECK(PathPattern("{path}.depth.tiff").expand("a/b/c.jpg") == "a/b/c.jpg.depth.tiff");
  CHECK(PathPattern("/x/{name}").expand("a/b.c.jpg") == "/x/b.c.jpg");
  CHECK(PathPattern("{stem}").expand("a/b.c.jpg") == "b.c");
  CHECK(PathPattern("{{{stem}}}").expand("a/b.jpg") == "{b}");
  CHECK_THROWS_AS(PathPattern("x/}"), UsageError);
}

TEST_CASE("label maps: 8- and 16-bit PNG, wrong size, missing, colour", "[cues][sources]") {
  test::TempDir dir;
  cv::Mat l8(20, 30, CV_8UC1, cv::Scalar(0));
  l8.at<std::uint8_t>(5, 7) = 9;  // row 5, column 7
  REQUIRE(cv::imwrite(dir.file("a.png"), l8));
  cv::Mat l16(20, 30, CV_16UC1, cv::Scalar(0));
  l16.at<std::uint16_t>(5, 7) = 300;
  l16.at<std::uint16_t>(19, 29) = 1000;
  REQUIRE(cv::imwrite(dir.file("b.png"), l16));
  cv::Mat colour(20, 30, CV_8UC3, cv::Scalar(1, 2, 3));
  REQUIRE(cv::imwrite(dir.file("c.png"), colour));
  cv::Mat small(10, 30, CV_8UC1, cv::Scalar(0));
  REQUIRE(cv::imwrite(dir.file("d.png"), small));

  const ImageMap m8 = ImageMap::load(dir.file("a.png"), MapKind::label);
  CHECK(m8.width() == 30);
  CHECK(m8.height() == 20);
  CHECK(m8.at(7, 5) == 9);
  CHECK(m8.type_name() == "8-bit");
  const ImageMap m16 = ImageMap::load(dir.file("b.png"), MapKind::label);
  CHECK(m16.at(7, 5) == 300);
  CHECK(m16.type_name() == "16-bit");
  CHECK_THROWS_AS(ImageMap::load(dir.file("nope.png"), MapKind::label), IoError);
  CHECK_THROWS_WITH(ImageMap::load(dir.file("c.png"), MapKind::label), Catch::Contains("3 channels"));
  write_text(dir.file("e.png"), "not an image");
  CHECK_THROWS_WITH(ImageMap::load(dir.file("e.png"), MapKind::label), Catch::Contains("not a readable image"));

  std::mt19937_64 rng(5);
  const Header h = base_header(16);
  const std::string pattern = dir.path().string() + "/{stem}.png";
  const Augmenter a(h, options({"label:1001,map=" + pattern, "kc:3x3"}));
  // Keypoints are sampled at the nearest pixel: (7.4, 4.6) -> column 7, row 5; (29.9, 19.9) -> the
  // last pixel.
  const ImageRecord out =
      apply(a, make_record(h, 30, 20, {kp(7.4F, 4.6F), kp(29.9F, 19.9F), kp(0, 0)}, rng, {}, "x/b.jpg"));
  CHECK(out.cue_values == std::vector<float>{300, 1000, 0});
  CHECK(out.descriptors.get(0, 16 + 300));
  CHECK(out.descriptors.get(1, 16 + 1000));
  CHECK(out.descriptors.get(2, 16));
  AugmentStats stats;
  CHECK_THROWS_WITH(a.apply(make_record(h, 30, 20, {kp(1, 1)}, rng, {}, "x/d.jpg"), "f: record 3", stats),
                    Catch::Contains("f: record 3 (image 'x/d.jpg'): label: " + dir.file("d.png") +
                                    ": the map is 30x10 pixels, the image 30x20"));
  CHECK_THROWS_AS(a.apply(make_record(h, 30, 20, {kp(1, 1)}, rng, {}, "x/missing.jpg"), "f: record 3", stats), IoError);
  CHECK_THROWS_WITH(a.apply(make_record(h, 30, 20, {kp(1, 1)}, rng, {}, "x/missing.jpg"), "f: record 3", stats),
                    Catch::Contains("(image 'x/missing.jpg'): label: " + dir.file("missing.png") + ": cannot open"));
  CHECK_THROWS_WITH(a.apply(make_record(h, 30, 20, {kp(1, 1)}, rng, {}, "x/c.jpg"), "f: record 3", stats),
                    Catch::Contains("a label map must have one channel of 8 or 16 bits"));
  // A label >= N from the map.
  const Augmenter b(h, options({"label:12,map=" + pattern}));
  CHECK_THROWS_WITH(b.apply(make_record(h, 30, 20, {kp(1, 1), kp(7, 5)}, rng, {}, "x/b.jpg"), "f: record 3", stats),
                    Catch::Contains("keypoint 1 (x=7, y=5): label: label 300 is not below 12"));
}

TEST_CASE("depth maps: 16-bit PNG times scale and 32-bit float TIFF", "[cues][sources]") {
  test::TempDir dir;
  cv::Mat d16(8, 8, CV_16UC1, cv::Scalar(0));
  d16.at<std::uint16_t>(2, 3) = 1500;  // 1.5 m at scale 0.001
  d16.at<std::uint16_t>(4, 4) = 9999;  // 9.999 m
  REQUIRE(cv::imwrite(dir.file("f.png"), d16));
  cv::Mat d32(8, 8, CV_32FC1, cv::Scalar(2.25F));
  d32.at<float>(1, 1) = std::numeric_limits<float>::quiet_NaN();
  REQUIRE(cv::imwrite(dir.file("f.tiff"), d32));
  const ImageMap t = ImageMap::load(dir.file("f.tiff"), MapKind::depth);
  CHECK(t.type_name() == "32-bit float");
  CHECK(t.at(0, 0) == 2.25);
  CHECK_THROWS_WITH(ImageMap::load(dir.file("f.tiff"), MapKind::label), Catch::Contains("32-bit float"));

  std::mt19937_64 rng(6);
  const Header h = base_header(32);
  const Augmenter png(h, options({"depth:4,map=" + dir.path().string() + "/{stem}.png,min=1,max=10,scale=0.001"}));
  const ImageRecord out = apply(png, make_record(h, 8, 8, {kp(3, 2), kp(4, 4)}, rng, {}, "f.jpg"));
  REQUIRE(png.header().cue_values == std::vector<std::string>{"depth"});
  CHECK(out.cue_values[0] == Approx(1.5));
  CHECK(out.cue_values[1] == Approx(9.999));
  CHECK(bit_string(out.descriptors, 0, 32, 3) == "000");  // (1.5 - 1) / 9 = 0.06
  CHECK(bit_string(out.descriptors, 1, 32, 3) == "111");  // 0.99
  AugmentStats stats;
  // Depth 0 (no measurement) is below min: an error, or clamped to min.
  CHECK_THROWS_WITH(
      png.apply(make_record(h, 8, 8, {kp(0, 0)}, rng, {}, "f.jpg"), "f: record 0", stats),
      Catch::Contains("keypoint 0 (x=0, y=0): depth: depth 0 is outside [1, 10) in " + dir.file("f.png")));

  const Augmenter tif(h, options({"depth:4,map=" + dir.path().string() + "/{stem}.tiff,min=0,max=4,mode=weighted"}, 1,
                                 Mode::append, OutOfRange::clamp));
  const ImageRecord o2 = apply(tif, make_record(h, 8, 8, {kp(0, 0), kp(1, 1)}, rng, {}, "f.jpg"), &stats);
  CHECK(bit_string(o2.cue_bits, 0, 0, 3) == "110");  // 2.25 / 4 = 0.56: interval 2
  CHECK(bit_string(o2.cue_bits, 1, 0, 3) == "000");  // NaN: clamped to min
  CHECK(o2.cue_values == std::vector<float>{2.25F, 0.0F});
  CHECK(stats.clamped == std::vector<std::uint64_t>{1});
}

TEST_CASE("column tables: TSV and CSV keyed by image name", "[cues][sources]") {
  test::TempDir dir;
  write_text(dir.file("gps.tsv"),
             "# image\teast\tnorth\theading\n"
             "query/0000000.jpg\t1.5\t-2\t90\n"
             "# a comment\n"
             "\n"
             "query/0000001.jpg\t3\t4\t180\r\n");
  write_text(dir.file("gps.csv"),
             "name,east,north\n"
             "\"a,b.jpg\",1,2\n"
             "plain.jpg, 5 ,6\n");
  const ColumnTable t = ColumnTable::load(dir.file("gps.tsv"), {"heading", "east"});
  CHECK(t.rows() == 2);
  REQUIRE(t.find("query/0000001.jpg"));
  CHECK(*t.find("query/0000001.jpg") == std::vector<double>{180, 3});
  CHECK(t.find("query/0000002.jpg") == nullptr);
  const ColumnTable csv = ColumnTable::load(dir.file("gps.csv"), {"north", "east"});
  CHECK(*csv.find("a,b.jpg") == std::vector<double>{2, 1});
  CHECK(*csv.find("plain.jpg") == std::vector<double>{6, 5});

  CHECK_THROWS_AS(ColumnTable::load(dir.file("none.tsv"), {"east"}), IoError);
  CHECK_THROWS_WITH(ColumnTable::load(dir.file("gps.tsv"), {"up"}),
                    Catch::Contains("gps.tsv: line 1: no column 'up' (the value columns are: east, north, heading)"));
  write_text(dir.file("dup.tsv"), "name\tv\na\t1\na\t2\n");
  CHECK_THROWS_WITH(ColumnTable::load(dir.file("dup.tsv"), {"v"}),
                    Catch::Contains("line 3: image 'a' has a row already (line 2)"));
  write_text(dir.file("short.tsv"), "name\tv\tw\na\t1\n");
  CHECK_THROWS_WITH(ColumnTable::load(dir.file("short.tsv"), {"v"}),
                    Catch::Contains("line 2: 2 fields, the header has 3"));
  write_text(dir.file("nan.tsv"), "name\tv\na\tn/a\n");
  CHECK_THROWS_WITH(ColumnTable::load(dir.file("nan.tsv"), {"v"}),
                    Catch::Contains("line 2: column 'v': 'n/a' is not a finite number"));

  std::mt19937_64 rng(7);
  const Header h = base_header(8);
  const std::string spec = "column:east+north,table=" + dir.file("gps.tsv") + ",intervals=4,min=0x-4,max=4x4";
  const Augmenter a(h, options({spec}, 2));
  CHECK(a.header().cue_values.empty());
  const ImageRecord out = apply(a, make_record(h, 10, 10, {kp(1, 1), kp(5, 5)}, rng, {}, "query/0000000.jpg"));
  // east 1.5 of [0, 4): interval 1; north -2 of [-4, 4): interval 0 (at 1/4 exactly: not above it).
  for (std::size_t i = 0; i < 2; ++i) {
    CHECK(bit_string(out.descriptors, i, 8, 6) == "100000");
    CHECK(bit_string(out.descriptors, i, 14, 6) == "100000");
  }
  AugmentStats stats;
  CHECK_THROWS_WITH(a.apply(make_record(h, 10, 10, {kp(1, 1)}, rng, {}, "query/0000009.jpg"), "f: record 9", stats),
                    Catch::Contains("f: record 9 (image 'query/0000009.jpg'): column: " + dir.file("gps.tsv") +
                                    " has no row for 'query/0000009.jpg'"));
  // north = 4 in the second row is outside [-4, 4).
  CHECK_THROWS_WITH(a.apply(make_record(h, 10, 10, {kp(1, 1)}, rng, {}, "query/0000001.jpg"), "f: record 1", stats),
                    Catch::Contains("column 'north' = 4"));
  const Augmenter c(h, options({spec}, 1, Mode::append, OutOfRange::clamp));
  const ImageRecord o2 = apply(c, make_record(h, 10, 10, {kp(1, 1), kp(2, 2)}, rng, {}, "query/0000001.jpg"), &stats);
  CHECK(stats.clamped == std::vector<std::uint64_t>{1});   // one image
  CHECK(bit_string(o2.descriptors, 0, 8, 6) == "110111");  // east 3: at 3/4 exactly; north clamped to the top
  // key= matches rows by another part of the name.
  write_text(dir.file("by_name.tsv"), "file\tt\n0000005.jpg\t0.7\n");
  const Augmenter k(h, options({"column:t,table=" + dir.file("by_name.tsv") + ",intervals=5,min=0,max=1,key={name}"}));
  const ImageRecord o3 = apply(k, make_record(h, 10, 10, {kp(1, 1)}, rng, {}, "ref/0000005.jpg"));
  CHECK(bit_string(o3.descriptors, 0, 8, 4) == "1110");
}

// ---------------------------------------------------------------------------------------------
// Header layout

TEST_CASE("the header records the layout and augmenting an augmented set adds to it", "[cues][layout]") {
  std::mt19937_64 rng(8);
  Header h = base_header(256, {"label"});
  h.history.push_back({"vpr-extract", "0.1.0", {"vpr-extract"}, "2026-12-13T00:00:00Z", {}});
  const Augmenter a(h, options({"kc:9x9", "label:12,mode=weighted,weight=8"}, 16));
  const Header& h1 = a.header();
  REQUIRE(h1.cues.size() == 2);
  CHECK(h1.base_bits == 256);
  CHECK(h1.descriptor_bits == 256 + 16 * 16);
  CHECK(h1.cue_bits == 12);
  CHECK(h1.cues[0] == CueLayout{"kc", "kc:9x9,weight=16", 16, 16, "append", 256, {{"u", 9}, {"v", 9}}});
  CHECK(h1.cues[1] ==
        CueLayout{
            "label", "label:12,mode=weighted,weight=8", 12, 8, "weighted", 0, {{"classes", 12}, {"values", "label"}}});
  CHECK(h1.augmented_bits() == 512 + 8 * 12);  // the paper's threshold: 10% of it
  CHECK(h1.history == h.history);
  CHECK_NOTHROW(validate(h1, "h1"));

  // A second run appends after the existing bits; base_bits stays.
  const Augmenter b(h1, options({"kc:5x3,name=kc53", "kc:2x2,name=corner,mode=weighted"}, 2));
  const Header& h2 = b.header();
  REQUIRE(h2.cues.size() == 4);
  CHECK(h2.base_bits == 256);
  CHECK(h2.descriptor_bits == 512 + 2 * 6);
  CHECK(h2.cues[2].offset == 512);
  CHECK(h2.cues[3].offset == 12);
  CHECK(h2.cue_bits == 14);
  CHECK(h2.augmented_bits() == 524 + 8 * 12 + 2 * 2);
  const ImageRecord r0 = make_record(h, 160, 120, {kp(80, 60), kp(3, 100)}, rng, {3, 5});
  const ImageRecord r1 = apply(a, r0);
  const ImageRecord r2 = apply(b, r1);
  for (std::size_t i = 0; i < r0.size(); ++i) {
    CHECK(hamming_range(r1.descriptors.row(i), r2.descriptors.row(i), 0, 512) == 0);  // earlier bits unchanged
    CHECK(hamming_range(r1.cue_bits.row(i), r2.cue_bits.row(i), 0, 12) == 0);
  }
  CHECK(bit_string(r2.cue_bits, 0, 12, 2) == "00");  // the image centre is in the lower halves
  CHECK(bit_string(r2.cue_bits, 1, 12, 2) == "10");

  // Asking for a cue that is there already is an error, naming it.
  CHECK_THROWS_AS(Augmenter(h1, options({"kc:5x5"})), LayoutError);
  CHECK_THROWS_WITH(Augmenter(h1, options({"kc:5x5"})),
                    Catch::Contains("cue 'kc' is already in the set (kc:9x9,weight=16"));
  CHECK_THROWS_AS(Augmenter(h, options({"kc:9x9", "kc:3x3"})), UsageError);
  // A map-based label cue would add a 'label' channel the input has already.
  CHECK_THROWS_WITH(Augmenter(h, options({"label:12,map=x/{stem}.png"})),
                    Catch::Contains("'label' cue value channel already"));
  // A second label cue from the same channel needs a name and values=.
  const Augmenter two(h1, options({"label:6,name=label6,values=label"}));
  CHECK(two.header().cues.back().params == nlohmann::json({{"classes", 6}, {"values", "label"}}));
  CHECK(bit_string(apply(two, r1).descriptors, 0, 512, 6) == "000100");  // label 3
  // Values taken from a channel the input lacks.
  CHECK_THROWS_WITH(Augmenter(h, options({"depth:4,min=0,max=1"})), Catch::Contains("no 'depth' cue value channel"));
  // Too wide.
  CHECK_THROWS_WITH(Augmenter(h, options({"kc:9x9"}, 70000)), Catch::Contains("more than the 1048576"));
  CHECK_THROWS_AS(Augmenter(h, AugmentOptions{}), UsageError);
  // Weight 0 keeps the layout entry but adds no bits in append mode (the paper's lambda = 0).
  const Augmenter z(h, options({"kc:9x9"}, 0));
  CHECK(z.header().descriptor_bits == 256);
  CHECK(z.header().cues.at(0).weight == 0);
  CHECK(apply(z, r0).descriptors == r0.descriptors);
}

// ---------------------------------------------------------------------------------------------
// Streaming

TEST_CASE("augment_stream keeps the order with any thread count and reports the first error", "[cues][stream]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 300;
  shape.max_keypoints = 30;
  shape.cue_value_channels = 1;
  DescriptorSet set = test::random_set(shape);
  io::write_set(dir.file("in.vprs"), io::Encoding::stream, set);
  auto run = [&](unsigned threads, const std::string& out, const std::vector<std::string>& specs, OutOfRange oor) {
    auto reader = io::open_reader(dir.file("in.vprs"));
    const Augmenter a(reader->header(), options(specs, 4, Mode::append, oor));
    auto writer = io::open_writer(dir.file(out), io::Encoding::stream, a.header());
    std::uint64_t last = 0;
    const AugmentStats stats =
        augment_stream(*reader, *writer, a, threads, [&](std::uint64_t done, auto) { last = done; });
    writer->finish();
    CHECK(last == 300);
    return stats;
  };
  const AugmentStats s1 = run(1, "t1.vprs", {"kc:9x9", "depth:4,min=-50,max=50,name=value0"}, OutOfRange::clamp);
  const AugmentStats s3 = run(3, "t3.vprs", {"kc:9x9", "depth:4,min=-50,max=50,name=value0"}, OutOfRange::clamp);
  CHECK(test::read_file(dir.file("t1.vprs")) == test::read_file(dir.file("t3.vprs")));
  CHECK(s1.images == 300);
  CHECK(s1.keypoints == s3.keypoints);
  CHECK(s1.clamped == s3.clamped);
  CHECK(s1.clamped[0] > 0);  // random_set puts keypoints anywhere in 640 x 640 on 640 x 480 images
  CHECK(s1.clamped[1] > 0);  // and cue values in [-100, 100)
  const DescriptorSet out = io::read_set(dir.file("t3.vprs"));
  REQUIRE(out.images.size() == 300);
  for (std::size_t i = 0; i < 300; ++i) CHECK(out.images[i].id == i);

  // With errors, the first failing record in input order is named, whatever the thread timing.
  for (const unsigned threads : {1U, 2U, 5U}) {
    auto reader = io::open_reader(dir.file("in.vprs"));
    const Augmenter a(reader->header(), options({"kc:9x9"}));
    auto writer = io::open_writer(dir.file("e.vprs"), io::Encoding::stream, a.header());
    std::size_t first_bad = 0;
    for (std::size_t i = 0; i < set.images.size(); ++i) {
      const auto& r = set.images[i];
      if (std::any_of(r.keypoints.begin(), r.keypoints.end(), [](const Keypoint& k) { return k.y >= 480.0F; })) {
        first_bad = i;
        break;
      }
    }
    CHECK_THROWS_WITH(augment_stream(*reader, *writer, a, threads),
                      Catch::Contains(dir.file("in.vprs") + ": record " + std::to_string(first_bad) + " (image"));
  }

  // A truncated input fails as truncated.
  const std::string bytes = test::read_file(dir.file("in.vprs"));
  test::write_file(dir.file("cut.vprs"), bytes.substr(0, bytes.size() / 2));
  for (const unsigned threads : {1U, 3U}) {
    auto reader = io::open_reader(dir.file("cut.vprs"));
    const Augmenter a(reader->header(), options({"kc:9x9"}, 1, Mode::append, OutOfRange::clamp));
    auto writer = io::open_writer(dir.file("c.vprs"), io::Encoding::stream, a.header());
    CHECK_THROWS_AS(augment_stream(*reader, *writer, a, threads), TruncatedError);
  }
}

// ---------------------------------------------------------------------------------------------
// Real images

TEST_CASE("corridor: the same keypoint location in revisited frames is closer with kc than random locations",
          "[cues][real]") {
  const std::vector<ImageRecord> queries = test::orb_records("corridor/query.txt");
  const std::vector<ImageRecord> refs = test::orb_records("corridor/ref.txt");
  REQUIRE(queries.size() == refs.size());
  Header h = test::orb_header();
  const std::uint32_t weight = 16;
  const Augmenter kc(h, options({"kc:9x9"}, weight));
  const std::uint32_t base = h.descriptor_bits, full = kc.header().descriptor_bits;

  // Over query i vs ref i: pairs (q, r) whose keypoints lie within 2 px of each other ("same
  // location") against pairs with random keypoints of the two frames.
  std::mt19937_64 rng(42);
  double same_base = 0, same_kc = 0, random_base = 0, random_kc = 0;
  std::uint64_t same_n = 0, random_n = 0, nn_base_hits = 0, nn_kc_hits = 0, nn_total = 0;
  const std::size_t pairs = std::min<std::size_t>(queries.size(), 40);
  for (std::size_t p = 0; p < pairs; ++p) {
    const ImageRecord q = apply(kc, queries[p]);
    const ImageRecord r = apply(kc, refs[p]);
    if (q.size() == 0 || r.size() == 0) continue;
    for (std::size_t i = 0; i < q.size(); ++i) {
      // Nearest neighbour by descriptor distance, with and without the cue: is it at the same place?
      std::uint32_t best_b = ~0U, best_k = ~0U;
      std::size_t arg_b = 0, arg_k = 0;
      for (std::size_t j = 0; j < r.size(); ++j) {
        const std::uint32_t db = hamming_range(q.descriptors.row(i), r.descriptors.row(j), 0, base);
        const std::uint32_t dk = hamming_range(q.descriptors.row(i), r.descriptors.row(j), 0, full);
        if (db < best_b) {
          best_b = db;
          arg_b = j;
        }
        if (dk < best_k) {
          best_k = dk;
          arg_k = j;
        }
        const float dx = q.keypoints[i].x - r.keypoints[j].x, dy = q.keypoints[i].y - r.keypoints[j].y;
        if (dx * dx + dy * dy <= 4.0F) {
          same_base += db;
          same_kc += dk;
          ++same_n;
        }
      }
      auto near = [&](std::size_t j) {
        const float dx = q.keypoints[i].x - r.keypoints[j].x, dy = q.keypoints[i].y - r.keypoints[j].y;
        return dx * dx + dy * dy <= 25.0F;
      };
      nn_base_hits += near(arg_b) ? 1U : 0U;
      nn_kc_hits += near(arg_k) ? 1U : 0U;
      ++nn_total;
      const std::size_t j = rng() % r.size();
      random_base += hamming_range(q.descriptors.row(i), r.descriptors.row(j), 0, base);
      random_kc += hamming_range(q.descriptors.row(i), r.descriptors.row(j), 0, full);
      ++random_n;
    }
  }
  REQUIRE(same_n > 500);
  REQUIRE(random_n > 1000);
  same_base /= static_cast<double>(same_n);
  same_kc /= static_cast<double>(same_n);
  random_base /= static_cast<double>(random_n);
  random_kc /= static_cast<double>(random_n);
  const double nn_base = static_cast<double>(nn_base_hits) / static_cast<double>(nn_total);
  const double nn_kc = static_cast<double>(nn_kc_hits) / static_cast<double>(nn_total);
  std::printf(
      "corridor, %zu query/ref pairs, ORB-256 + kc:9x9 x%u: same location (<= 2 px, %llu pairs): %.1f bits "
      "(base %.1f); random locations: %.1f bits (base %.1f); NN within 5 px: %.1f%% with kc, %.1f%% without\n",
      pairs, weight, static_cast<unsigned long long>(same_n), same_kc, same_base, random_kc, random_base, 100 * nn_kc,
      100 * nn_base);
  CHECK(same_kc < random_kc);
  // kc adds (almost) nothing to same-location pairs and W x the interval distance to random ones.
  CHECK(same_kc - same_base < 0.5 * weight);
  CHECK(random_kc - random_base > 2.0 * weight);
  CHECK((random_kc - same_kc) > (random_base - same_base) + 1.0 * weight);
  // The nearest neighbour is more often at the same place with kc.
  CHECK(nn_kc > nn_base);
}

#include "testdata.hpp"

#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace vpr::test {

void randomize_row(BitMatrix& m, std::size_t r, std::mt19937_64& rng) {
  std::uint64_t* row = m.row(r);
  for (std::size_t w = 0; w < m.stride_words(); ++w) row[w] = rng();
  const std::size_t rem = m.bits() % 64;
  if (rem != 0) row[m.stride_words() - 1] &= (std::uint64_t{1} << rem) - 1;
}

PlanarPair planar_pair(const PlanarPairShape& s) {
  std::mt19937_64 rng(s.seed);
  PlanarPair p;
  p.header.descriptor = "random";
  p.header.base_bits = p.header.descriptor_bits = 256;
  std::uniform_real_distribution<float> ux(0, s.width), uy(0, s.height);
  std::uniform_real_distribution<double> noise(-s.noise_px, s.noise_px);
  std::uniform_int_distribution<std::uint32_t> bit(0, 255);
  const std::size_t seen = s.inliers + s.outliers, nq = seen + s.distractors, nr = seen + s.distractors;
  p.query = ImageRecord::empty_for(p.header);
  p.reference = ImageRecord::empty_for(p.header);
  p.query.name = "query.png";
  p.reference.name = "reference.png";
  p.query.id = 0;
  p.reference.id = 1;
  for (ImageRecord* r : {&p.query, &p.reference}) {
    r->width = static_cast<std::uint32_t>(s.width);
    r->height = static_cast<std::uint32_t>(s.height);
  }
  p.query.descriptors.resize(nq);
  p.reference.descriptors.resize(nr);
  // Reference slot of each reappearing query keypoint: a shuffled order.
  std::vector<std::uint32_t> slot(nr);
  for (std::uint32_t k = 0; k < nr; ++k) slot[k] = k;
  std::shuffle(slot.begin(), slot.end(), rng);
  p.reference.keypoints.resize(nr);
  p.inlier.assign(nq, false);
  p.counterpart.assign(nq, UINT32_MAX);
  std::vector<bool> used(nr, false);
  for (std::size_t i = 0; i < nq; ++i) {
    Keypoint kp;
    kp.x = ux(rng);
    kp.y = uy(rng);
    kp.size = 31;
    p.query.keypoints.push_back(kp);
    randomize_row(p.query.descriptors, i, rng);
    if (i >= seen) continue;
    const std::uint32_t j = slot[i];
    used[j] = true;
    p.counterpart[i] = j;
    Keypoint& rk = p.reference.keypoints[j];
    rk.size = 31;
    if (i < s.inliers) {
      const auto& h = s.h;
      const double x = kp.x, y = kp.y;
      const double w = h[6] * x + h[7] * y + h[8];
      rk.x = static_cast<float>((h[0] * x + h[1] * y + h[2]) / w + noise(rng));
      rk.y = static_cast<float>((h[3] * x + h[4] * y + h[5]) / w + noise(rng));
      p.inlier[i] = true;
    } else {
      rk.x = ux(rng);
      rk.y = uy(rng);
    }
    std::copy_n(p.query.descriptors.row(i), p.query.descriptors.stride_words(), p.reference.descriptors.row(j));
    for (std::uint32_t f = 0; f < s.flips; ++f) {
      const std::uint32_t b = bit(rng);
      p.reference.descriptors.set(j, b, !p.reference.descriptors.get(j, b));
    }
  }
  for (std::size_t j = 0; j < nr; ++j)
    if (!used[j]) {
      p.reference.keypoints[j].x = ux(rng);
      p.reference.keypoints[j].y = uy(rng);
      p.reference.keypoints[j].size = 31;
      randomize_row(p.reference.descriptors, j, rng);
    }
  return p;
}

DescriptorSet random_set(const SetShape& s) {
  std::mt19937_64 rng(s.seed);
  DescriptorSet set;
  Header& h = set.header;
  h.descriptor = "random";
  h.base_bits = s.base_bits;
  h.descriptor_bits = s.base_bits + s.kc_bits * s.kc_weight;
  if (s.kc_bits > 0 && s.kc_weight > 0)
    h.cues.push_back({"kc",
                      "kc:9x9,weight=" + std::to_string(s.kc_weight),
                      s.kc_bits,
                      s.kc_weight,
                      "append",
                      s.base_bits,
                      {{"u", 9}, {"v", 9}}});
  if (s.weighted_bits > 0) {
    h.cues.push_back({"label",
                      "label:" + std::to_string(s.weighted_bits),
                      s.weighted_bits,
                      4,
                      "weighted",
                      0,
                      {{"classes", s.weighted_bits}}});
    h.cue_bits = s.weighted_bits;
  }
  for (std::uint32_t c = 0; c < s.cue_value_channels; ++c) h.cue_values.push_back("value" + std::to_string(c));
  h.extractor = {{"descriptor", "random"}, {"seed", s.seed}};
  h.history.push_back({"vpr-test",
                       "0.0.0",
                       {"vpr-test", "--seed", std::to_string(s.seed)},
                       "2026-12-13T00:00:00Z",
                       {{"note", "generated"}}});
  std::uniform_real_distribution<float> coord(0.0f, 640.0f);
  for (std::size_t i = 0; i < s.images; ++i) {
    ImageRecord r = ImageRecord::empty_for(h);
    r.id = i;
    r.name = "images/img" + std::to_string(i) + ".png";
    r.width = 640;
    r.height = 480;
    const std::size_t n = i == 0 ? s.max_keypoints : rng() % (s.max_keypoints + 1);
    r.descriptors.resize(n);
    if (h.cue_bits > 0) r.cue_bits.resize(n);
    for (std::size_t k = 0; k < n; ++k) {
      r.keypoints.push_back({coord(rng), coord(rng), 31.0f * static_cast<float>(k % 3 + 1),
                             static_cast<float>(rng() % 360), std::uniform_real_distribution<float>(0, 1)(rng),
                             static_cast<std::int32_t>(rng() % 8)});
      randomize_row(r.descriptors, k, rng);
      if (h.cue_bits > 0) randomize_row(r.cue_bits, k, rng);
      for (std::uint32_t c = 0; c < s.cue_value_channels; ++c)
        r.cue_values.push_back(std::uniform_real_distribution<float>(-100, 100)(rng));
    }
    set.images.push_back(std::move(r));
  }
  return set;
}

std::uint32_t naive_search_distance(const Header& h, const ImageRecord& a, std::size_t i, const ImageRecord& b,
                                    std::size_t j) {
  std::uint32_t d = 0;
  for (std::uint32_t k = 0; k < h.descriptor_bits; ++k)
    d += a.descriptors.get(i, k) != b.descriptors.get(j, k) ? 1U : 0U;
  for (const CueLayout& c : h.cues) {
    if (c.mode != "weighted") continue;
    for (std::uint32_t k = 0; k < c.bits; ++k)
      d += c.weight * (a.cue_bits.get(i, c.offset + k) != b.cue_bits.get(j, c.offset + k) ? 1U : 0U);
  }
  return d;
}

TempDir::TempDir() {
  static std::mt19937_64 rng{std::random_device{}()};
  for (int i = 0; i < 100; ++i) {
    auto p = std::filesystem::temp_directory_path() /
             ("vpr-test-" + std::to_string(::getpid()) + "-" + std::to_string(rng() % 1000000000));
    if (std::filesystem::create_directory(p)) {
      path_ = p;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary directory");
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  if (!out) throw std::runtime_error("cannot write " + path);
}

std::vector<ExpectedFailure> expected_failures(const std::string& tsv_path) {
  std::istringstream in(read_file(tsv_path));
  std::vector<ExpectedFailure> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    ExpectedFailure row;
    std::getline(fields, row.file, '\t');
    std::getline(fields, row.kind, '\t');
    std::getline(fields, row.message);
    rows.push_back(std::move(row));
  }
  return rows;
}

}  // namespace vpr::test

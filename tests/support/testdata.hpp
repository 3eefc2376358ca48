// Generated descriptor sets with known content for the tests.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>

namespace vpr::test {

struct SetShape {
  std::uint32_t base_bits = 256;
  std::uint32_t kc_bits = 0;        // an append-mode cue of this many bits ...
  std::uint32_t kc_weight = 0;      // ... repeated this many times
  std::uint32_t weighted_bits = 0;  // a weighted-mode cue stored once in the cue bits
  std::uint32_t cue_value_channels = 0;
  std::size_t images = 3;
  std::size_t max_keypoints = 20;  // per image, uniformly 0..max (image 0 always has max)
  std::uint64_t seed = 1;
};

// A random set that satisfies every rule of the model.
DescriptorSet random_set(const SetShape& shape);
// A random packed string of `bits` bits with zero padding into row r of m.
void randomize_row(BitMatrix& m, std::size_t r, std::mt19937_64& rng);

// Two views of a textured plane under a known homography (geometric verification's known answer).
struct PlanarPairShape {
  std::array<double, 9> h{1, 0, 0, 0, 1, 0, 0, 0, 1};  // query -> reference, row-major 3x3
  std::size_t inliers = 200;                           // query keypoints seen in the reference at H x (+ noise)
  std::size_t outliers = 100;                          // query keypoints whose descriptor reappears at a random place
  std::size_t distractors = 100;                       // unrelated keypoints in each image
  double noise_px = 0.5;                               // uniform position noise in [-noise, noise] of the inliers
  std::uint32_t flips = 8;                             // bits flipped in every reappearing descriptor
  float width = 640, height = 480;
  std::uint64_t seed = 1;
};
struct PlanarPair {
  Header header;  // "random" 256-bit descriptors, no cue
  ImageRecord query, reference;
  std::vector<bool> inlier;                // per query keypoint: seen where H puts it
  std::vector<std::uint32_t> counterpart;  // per query keypoint: its reference keypoint (or UINT32_MAX)
};
// Query keypoints uniform in the image, in shuffled order in the reference.
PlanarPair planar_pair(const PlanarPairShape& shape);

// The search distance between descriptor i of a and descriptor j of b, bit by bit: Hamming distance of
// the descriptors plus weight x Hamming distance of every weighted-mode cue (formats/cues.md).
std::uint32_t naive_search_distance(const Header& h, const ImageRecord& a, std::size_t i, const ImageRecord& b,
                                    std::size_t j);

// A fresh, empty directory under the system temp dir, removed by the destructor.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  std::filesystem::path path_;
};

std::string read_file(const std::string& path);

// One row of an examples folder's invalid/EXPECTED.tsv: `file<TAB>kind<TAB>message`, where kind is
// truncated, version or format and message a substring of the error. '#' lines and blank lines are skipped.
struct ExpectedFailure {
  std::string file, kind, message;
};
std::vector<ExpectedFailure> expected_failures(const std::string& tsv_path);
void write_file(const std::string& path, const std::string& bytes);

}  // namespace vpr::test

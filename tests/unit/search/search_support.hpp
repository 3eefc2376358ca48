// Helpers shared by the tests of the search methods (test_hbst, test_lsh, test_bow): headers and
// records built by hand, and access to an index file's payload for crafted corruptions.
#pragma once

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::searchtest {

using search::Hit;

inline Header plain_header(std::uint32_t bits = 256) {
  Header h;
  h.descriptor = "test";
  h.descriptor_bits = bits;
  h.base_bits = bits;
  return h;
}

// A header with one weighted-mode cue "kc" of `bits` bits and weight `weight` (formats/cues.md).
inline Header weighted_header(std::uint32_t bits, std::uint32_t weight) {
  Header h = plain_header();
  h.cues.push_back({"kc", "kc:9x9,weight=" + std::to_string(weight) + ",mode=weighted", bits, weight, "weighted", 0,
                    {{"u", 9}, {"v", 9}}});
  h.cue_bits = bits;
  return h;
}

inline ImageRecord record(const Header& h, std::uint64_t id, const BitMatrix& descriptors, const BitMatrix* cues = nullptr) {
  ImageRecord r = ImageRecord::empty_for(h);
  r.id = id;
  r.name = "images/img" + std::to_string(id) + ".png";
  r.width = 640;
  r.height = 480;
  r.descriptors = descriptors;
  r.keypoints.resize(descriptors.rows());
  if (cues != nullptr) r.cue_bits = *cues;
  validate(r, h, "test record");
  return r;
}

// A matrix of `rows` strings with the given set bits.
inline BitMatrix rows_with_bits(std::uint32_t width, const std::vector<std::vector<std::uint32_t>>& bits) {
  BitMatrix m(width, bits.size());
  for (std::size_t r = 0; r < bits.size(); ++r)
    for (std::uint32_t b : bits[r]) m.set(r, b, true);
  return m;
}

// One descriptor (row r of image `image`) as a query record of its own.
inline ImageRecord single(const Header& h, const ImageRecord& src, std::size_t r) {
  BitMatrix d(h.descriptor_bits, 1);
  std::copy_n(src.descriptors.row(r), d.stride_words(), d.row(0));
  if (h.cue_bits == 0) return record(h, 1000000, d);
  BitMatrix c(h.cue_bits, 1);
  std::copy_n(src.cue_bits.row(r), c.stride_words(), c.row(0));
  return record(h, 1000000, d, &c);
}

inline std::uint32_t matches_of(const std::vector<Hit>& hits, std::uint32_t image) {
  for (const Hit& h : hits)
    if (h.image == image) return h.matches;
  return 0;
}

struct FileParts {
  std::string before;   // everything before the payload
  std::string payload;  // the payload bytes
};

inline FileParts split_file(const std::string& file) {
  REQUIRE(file.size() >= 16);
  std::uint64_t length = 0;
  std::memcpy(&length, file.data() + file.size() - 12, 8);
  REQUIRE(length + 16 <= file.size());
  const std::size_t start = file.size() - 16 - static_cast<std::size_t>(length);
  return {file.substr(0, start), file.substr(start, static_cast<std::size_t>(length))};
}

// A file with `payload` in place of the stored one, with a correct trailer (length and CRC).
inline std::string with_payload(const std::string& before, const std::string& payload) {
  std::string out = before + payload;
  const std::uint64_t length = payload.size();
  const std::uint32_t crc = io::crc32_update(0, out.data(), out.size());
  out += "END!";
  out.append(reinterpret_cast<const char*>(&length), 8);
  out.append(reinterpret_cast<const char*>(&crc), 4);
  return out;
}

inline std::unique_ptr<search::Index> build(const std::string& spec, const DescriptorSet& db) {
  auto index = search::create_index(spec, db.header);
  for (const ImageRecord& r : db.images) index->add(r);
  index->train();
  return index;
}

}  // namespace vpr::searchtest

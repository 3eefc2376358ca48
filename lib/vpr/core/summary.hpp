// Statistics of a descriptor set, accumulated record by record (vpr-inspect --summary).
#pragma once

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>

namespace vpr {

struct MinMedianMax {
  double min = 0, median = 0, max = 0;
};

struct SetSummary {
  std::uint64_t images = 0;
  std::uint64_t descriptors = 0;
  MinMedianMax keypoints_per_image;
  // Fraction of ones of each descriptor bit over all descriptors (descriptor_bits entries).
  std::vector<double> ones_fraction;
  MinMedianMax ones;                // over all descriptor bits
  MinMedianMax ones_base;           // over the base descriptor bits only (before appended cues)
  std::uint64_t constant_bits = 0;  // descriptor bits that are 0 or 1 in every descriptor (if any)
};

class SummaryAccumulator {
 public:
  explicit SummaryAccumulator(const Header& header);
  void add(const ImageRecord& record);
  SetSummary result() const;

 private:
  Header header_;
  std::uint64_t images_ = 0, descriptors_ = 0;
  std::vector<std::uint32_t> per_image_;
  std::vector<std::uint64_t> ones_;  // per bit
};

// The median of values (mean of the two middle ones for an even count), 0 for none.
double median(std::vector<double> values);

nlohmann::json to_json(const SetSummary& s);

}  // namespace vpr

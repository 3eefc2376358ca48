#include "real_data.hpp"

#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>

namespace vpr::test {

namespace {

const features::Extractor& orb() {
  static const features::Extractor extractor([] {
    features::ExtractorOptions o;
    o.descriptor = "orb";
    o.max_features = 1000;
    return o;
  }());
  return extractor;
}

ImageRecord record(const std::string& path, const std::string& name, std::size_t id) {
  ImageRecord r = orb().extract(features::load_gray(path));
  r.id = id;
  r.name = name;
  return r;
}

}  // namespace

std::string data_path(const std::string& relative) { return std::string(VPR_SOURCE_DIR) + "/tests/data/" + relative; }

Header orb_header() { return orb().header(); }

std::vector<ImageRecord> orb_records(const std::string& list) {
  std::vector<ImageRecord> records;
  for (const features::ImageEntry& e : features::read_image_list(data_path(list)))
    records.push_back(record(e.path, e.name, records.size()));
  return records;
}

std::vector<ImageRecord> orb_records(const std::string& folder, const std::vector<std::string>& names) {
  std::vector<ImageRecord> records;
  for (const std::string& name : names) records.push_back(record(data_path(folder + "/" + name), name, records.size()));
  return records;
}

}  // namespace vpr::test

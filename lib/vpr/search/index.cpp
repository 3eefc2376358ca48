#include <vpr/search/index.hpp>

#include <algorithm>
#include <cmath>

#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::search {

namespace {

// The layout part of a header: what a search depends on, without provenance.
Header layout_only(const Header& h) {
  Header out = h;
  out.history.clear();
  return out;
}

std::string param_text(const nlohmann::json& v) {
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

}  // namespace

Index::Index(std::string method, const Header& layout)
    : method_(std::move(method)), layout_(layout_only(layout)), metric_(layout_) {}

std::string Index::spec() const {
  std::string s = method_;
  char sep = ':';
  const nlohmann::json all = params();
  for (const auto& [key, value] : all.items()) {  // nlohmann::json objects iterate in key order
    s += sep + key + "=" + param_text(value);
    sep = ',';
  }
  return s;
}

void Index::check_layout(const Header& other, const std::string& what) const {
  if (!layout_.same_layout(other))
    throw FormatError(what + ": descriptor layout " + other.layout_string() + " differs from the index's " +
                      layout_.layout_string());
}

std::uint32_t Index::add(const ImageRecord& record) {
  if (images_.size() >= std::numeric_limits<std::uint32_t>::max())
    throw UsageError("an index holds at most 2^32 - 1 images");
  if (record.size() > std::numeric_limits<std::uint32_t>::max())
    throw FormatError("image '" + record.name + "': too many descriptors for one image");
  const BitMatrix rows = metric_.pack(record);
  const auto position = static_cast<std::uint32_t>(images_.size());
  images_.push_back({record.id, record.name, record.width, record.height, static_cast<std::uint32_t>(record.size())});
  try {
    add_rows(position, rows);
  } catch (...) {
    images_.pop_back();
    throw;
  }
  descriptors_ += record.size();
  return position;
}

void Index::restore_images(std::vector<ImageInfo> images) {
  descriptors_ = 0;
  for (const ImageInfo& image : images) descriptors_ += image.descriptors;
  images_ = std::move(images);
}

const std::vector<std::string>& Index::scores() const { return search::method(method_).scores; }

std::string Index::resolve_score(const std::string& score) const {
  const std::vector<std::string>& known = scores();
  if (score.empty()) return known.front();
  if (std::find(known.begin(), known.end(), score) != known.end()) return score;
  throw UsageError("--score " + score + ": method " + method_ + " offers " + join(known));
}

void rank_hits(std::vector<Hit>& hits, std::size_t top) {
  const auto better = [](const Hit& a, const Hit& b) {
    return a.score != b.score ? a.score > b.score : a.image < b.image;
  };
  if (top != 0 && top < hits.size()) {
    std::partial_sort(hits.begin(), hits.begin() + static_cast<std::ptrdiff_t>(top), hits.end(), better);
    hits.resize(top);
  } else {
    std::sort(hits.begin(), hits.end(), better);
  }
}

std::uint32_t threshold_from_ratio(double ratio, std::uint64_t bits) {
  if (!(ratio >= 0.0 && ratio <= 1.0))
    throw UsageError("--threshold-ratio must be in [0, 1], got " + std::to_string(ratio));
  // A tiny epsilon keeps 0.1 * 270 = 26.999... from flooring to 26 (the paper's code computed the
  // product in double as well, but from exact decimal inputs such as 27.0).
  const double tau = std::floor(ratio * static_cast<double>(bits) + 1e-9);
  return tau >= 1.0 ? static_cast<std::uint32_t>(tau) - 1 : 0;
}

}  // namespace vpr::search

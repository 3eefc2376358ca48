// Implements formats/descriptor-set.md sec. 2 (the model) and sec. 3 (the header JSON).
#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/name.hpp>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/number.hpp>

namespace vpr {

using namespace json_fields;

namespace {

// Upper bound on a declared bit width; larger values are treated as corrupt input rather than
// honoured with a huge allocation (formats/descriptor-set.md sec. 2).
constexpr std::uint32_t kMaxBits = 1U << 20;

}  // namespace

std::optional<FormatVersion> parse_format_version(std::string_view text) {
  const auto dot = text.find('.');
  if (dot == std::string_view::npos) return std::nullopt;
  const auto major = parse_number<std::uint16_t>(text.substr(0, dot));
  const auto minor = parse_number<std::uint16_t>(text.substr(dot + 1));
  if (!major || !minor) return std::nullopt;
  return FormatVersion{*major, *minor};
}

void check_readable_version(FormatVersion found, const std::string& what) {
  if (found.major > kDescriptorSetVersion.major)
    throw VersionError(what + ": format version " + found.str() + " is newer than this program reads (" +
                       kDescriptorSetVersion.str() + "); upgrade vpr-cues");
  if (found.major < 1) throw VersionError(what + ": format version " + found.str() + " is not a valid version");
}

std::uint64_t Header::augmented_bits() const {
  std::uint64_t total = descriptor_bits;
  for (const auto& cue : cues)
    if (cue.mode == "weighted") total += std::uint64_t{cue.weight} * cue.bits;
  return total;
}

bool Header::same_layout(const Header& other) const {
  return descriptor == other.descriptor && descriptor_bits == other.descriptor_bits && base_bits == other.base_bits &&
         cue_bits == other.cue_bits && cues == other.cues;
}

std::string Header::layout_string() const {
  std::ostringstream out;
  out << descriptor << " " << base_bits << " bits";
  for (const auto& cue : cues)
    out << " + " << cue.spec << " [" << cue.bits << " bits x" << cue.weight << " " << cue.mode << "]";
  out << " = " << descriptor_bits << " stored bits";
  if (cue_bits > 0) out << " + " << cue_bits << " cue bits";
  return out.str();
}

void validate(const Header& h, const std::string& what) {
  if (h.descriptor.empty()) fail(what, "descriptor.type", "empty");
  if (h.descriptor_bits == 0) fail(what, "descriptor.bits", "must be at least 1");
  if (h.descriptor_bits > kMaxBits)
    fail(what, "descriptor.bits",
         std::to_string(h.descriptor_bits) + " exceeds the limit of " + std::to_string(kMaxBits));
  if (h.cue_bits > kMaxBits)
    fail(what, "cue_bits", std::to_string(h.cue_bits) + " exceeds the limit of " + std::to_string(kMaxBits));
  if (h.base_bits == 0 || h.base_bits > h.descriptor_bits)
    fail(what, "descriptor.base_bits",
         std::to_string(h.base_bits) + " must be between 1 and descriptor.bits (" + std::to_string(h.descriptor_bits) +
             ")");

  // Append-mode cues tile [base_bits, descriptor_bits), weighted-mode cues tile [0, cue_bits).
  std::vector<std::pair<std::uint64_t, std::uint64_t>> appended, weighted;
  std::set<std::string> names;
  for (std::size_t i = 0; i < h.cues.size(); ++i) {
    const auto& c = h.cues[i];
    const std::string field = "cues[" + std::to_string(i) + "]";
    if (c.name.empty()) fail(what, field + ".name", "empty");
    if (!names.insert(c.name).second) fail(what, field + ".name", "cue '" + c.name + "' appears twice");
    if (c.bits == 0) fail(what, field + ".bits", "must be at least 1");
    if (c.mode == "append")
      appended.emplace_back(c.offset, std::uint64_t{c.offset} + std::uint64_t{c.bits} * c.weight);
    else if (c.mode == "weighted")
      weighted.emplace_back(c.offset, std::uint64_t{c.offset} + c.bits);
    else
      fail(what, field + ".mode", "'" + c.mode + "' is neither 'append' nor 'weighted'");
  }
  auto check_tiling = [&](auto& ranges, std::uint64_t begin, std::uint64_t end, const char* region) {
    std::sort(ranges.begin(), ranges.end());
    std::uint64_t at = begin;
    for (const auto& [b, e] : ranges) {
      if (b != at)
        fail(what, "cues",
             std::string(region) + ": cue bits at offset " + std::to_string(b) + " do not follow bit " +
                 std::to_string(at) + " (gap or overlap)");
      at = e;
    }
    if (at != end)
      fail(what, "cues",
           std::string(region) + ": cues cover bits " + std::to_string(begin) + ".." + std::to_string(at) +
               " but the region ends at " + std::to_string(end));
  };
  check_tiling(appended, h.base_bits, h.descriptor_bits, "appended cues");
  check_tiling(weighted, 0, h.cue_bits, "weighted cues");

  std::set<std::string> value_names;
  for (std::size_t i = 0; i < h.cue_values.size(); ++i) {
    if (h.cue_values[i].empty()) fail(what, "cue_values[" + std::to_string(i) + "]", "empty name");
    if (!value_names.insert(h.cue_values[i]).second)
      fail(what, "cue_values[" + std::to_string(i) + "]", "'" + h.cue_values[i] + "' appears twice");
  }
  for (std::size_t i = 0; i < h.history.size(); ++i)
    if (h.history[i].program.empty()) fail(what, "history[" + std::to_string(i) + "].program", "empty");
}

nlohmann::json to_json(const Header& h) {
  nlohmann::json j;
  j["descriptor"] = {{"type", h.descriptor}, {"bits", h.descriptor_bits}, {"base_bits", h.base_bits}};
  j["cues"] = nlohmann::json::array();
  for (const auto& c : h.cues)
    j["cues"].push_back({{"name", c.name},
                         {"spec", c.spec},
                         {"bits", c.bits},
                         {"weight", c.weight},
                         {"mode", c.mode},
                         {"offset", c.offset},
                         {"params", c.params}});
  j["cue_bits"] = h.cue_bits;
  j["cue_values"] = h.cue_values;
  j["extractor"] = h.extractor;
  j["history"] = nlohmann::json::array();
  for (const auto& e : h.history) j["history"].push_back(to_json(e));
  return j;
}

ProvenanceEntry provenance_from_json(const nlohmann::json& e, const std::string& what, const std::string& field) {
  if (!e.is_object()) fail(what, field, "expected an object");
  const std::string path = field + ".";
  ProvenanceEntry entry;
  entry.program = get_string(e, "program", what, path);
  entry.version = get_string(e, "version", what, path);
  entry.time = get_string(e, "time", what, path);
  entry.argv = get_strings(e, "argv", what, path);
  entry.details = get_object(e, "details", what, path);
  return entry;
}

nlohmann::json to_json(const ProvenanceEntry& e, Details details) {
  nlohmann::json j = {{"program", e.program}, {"version", e.version}, {"argv", e.argv}, {"time", e.time}};
  if (details == Details::kAlways || !e.details.empty()) j["details"] = e.details;
  return j;
}

Header header_from_json(const nlohmann::json& j, const std::string& what) {
  if (!j.is_object()) fail(what, "header", "expected a JSON object, found " + std::string(j.type_name()));
  Header h;
  const auto& d = require(j, "descriptor", what, "");
  if (!d.is_object()) fail(what, "descriptor", "expected an object");
  h.descriptor = get_string(d, "type", what, "descriptor.");
  h.descriptor_bits = get_u32(d, "bits", what, "descriptor.");
  h.base_bits = d.contains("base_bits") ? get_u32(d, "base_bits", what, "descriptor.") : h.descriptor_bits;

  const auto& cues = get_array(j, "cues", what, "");
  for (std::size_t i = 0; i < cues.size(); ++i) {
    const std::string path = "cues[" + std::to_string(i) + "].";
    const auto& c = cues[i];
    if (!c.is_object()) fail(what, path.substr(0, path.size() - 1), "expected an object");
    CueLayout cue;
    cue.name = get_string(c, "name", what, path);
    cue.spec = get_string(c, "spec", what, path);
    cue.bits = get_u32(c, "bits", what, path);
    cue.weight = get_u32(c, "weight", what, path);
    cue.mode = get_string(c, "mode", what, path);
    cue.offset = get_u32(c, "offset", what, path);
    cue.params = get_object(c, "params", what, path);
    h.cues.push_back(std::move(cue));
  }
  h.cue_bits = get_u32(j, "cue_bits", what, "");
  h.cue_values = get_strings(j, "cue_values", what, "");
  h.extractor = get_object(j, "extractor", what, "");
  const auto& history = get_array(j, "history", what, "");
  for (std::size_t i = 0; i < history.size(); ++i) {
    h.history.push_back(provenance_from_json(history[i], what, "history[" + std::to_string(i) + "]"));
  }
  validate(h, what);
  return h;
}

ImageRecord ImageRecord::empty_for(const Header& header) {
  ImageRecord r;
  r.descriptors = BitMatrix(header.descriptor_bits);
  r.cue_bits = BitMatrix(header.cue_bits);
  return r;
}

void validate(const ImageRecord& r, const Header& h, const std::string& what) {
  const std::size_t n = r.keypoints.size();
  auto bad = [&](const std::string& field, const std::string& msg) { fail(what, field, msg); };
  // An empty name is left to the readers that rely on names (UniqueNames): records made in memory by
  // the library (extract, then augment) get their names from the tools.
  if (const std::string problem = r.name.empty() ? std::string() : name_problem(r.name); !problem.empty())
    bad("name", "'" + printable(r.name) + "' " + problem + " (names are UTF-8, fit in one TSV field, at most " +
                    std::to_string(kMaxNameBytes) + " bytes)");
  if (r.descriptors.bits() != h.descriptor_bits)
    bad("descriptors", "width " + std::to_string(r.descriptors.bits()) + " bits, header declares " +
                           std::to_string(h.descriptor_bits));
  if (r.descriptors.rows() != n)
    bad("descriptors", std::to_string(r.descriptors.rows()) + " rows for " + std::to_string(n) + " keypoints");
  if (r.descriptors.padding_dirty()) bad("descriptors", "padding bits past the declared width are set");
  if (r.cue_values.size() != n * h.cue_values.size())
    bad("cue_values", std::to_string(r.cue_values.size()) + " values, expected " + std::to_string(n) + " keypoints x " +
                          std::to_string(h.cue_values.size()) + " channels");
  if (r.cue_bits.bits() != h.cue_bits)
    bad("cue_bits",
        "width " + std::to_string(r.cue_bits.bits()) + " bits, header declares " + std::to_string(h.cue_bits));
  const std::size_t cue_rows = h.cue_bits > 0 ? n : 0;
  if (r.cue_bits.rows() != cue_rows)
    bad("cue_bits", std::to_string(r.cue_bits.rows()) + " rows, expected " + std::to_string(cue_rows));
  if (r.cue_bits.padding_dirty()) bad("cue_bits", "padding bits past the declared width are set");
  for (std::size_t i = 0; i < n; ++i) {
    const Keypoint& k = r.keypoints[i];
    if (!std::isfinite(k.x) || !std::isfinite(k.y) || !std::isfinite(k.size) || !std::isfinite(k.angle) ||
        !std::isfinite(k.response))
      bad("keypoints[" + std::to_string(i) + "]", "non-finite value");
  }
  for (std::size_t i = 0; i < r.cue_values.size(); ++i)
    if (!std::isfinite(r.cue_values[i]))
      bad("cue_values[" + std::to_string(i / std::max<std::size_t>(1, h.cue_values.size())) + "]", "non-finite value");
}

}  // namespace vpr

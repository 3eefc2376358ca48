// The descriptor-set model (formats/descriptor-set.md): a header and one record per image.
// Every encoding (stream, HDF5, text) stores exactly this model, so conversions are lossless.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/bits.hpp>

namespace vpr {

// Version of the descriptor-set model and of its three encodings (formats/descriptor-set.md).
struct FormatVersion {
  std::uint16_t major = 0;
  std::uint16_t minor = 0;
  std::string str() const { return std::to_string(major) + "." + std::to_string(minor); }
  friend bool operator==(const FormatVersion&, const FormatVersion&) = default;
};
inline constexpr FormatVersion kDescriptorSetVersion{1, 1};
// "MAJOR.MINOR" (decimal, parse_number's rules for each part) as a version, or nothing.
std::optional<FormatVersion> parse_format_version(std::string_view text);

// Throws VersionError if a file of version `found` cannot be read by this build (newer major).
// `what` names the file. Older versions and newer minors of the same major are accepted.
void check_readable_version(FormatVersion found, const std::string& what);

struct Keypoint {
  float x = 0;         // column, pixels, origin at the top-left pixel's centre as in OpenCV
  float y = 0;         // row, pixels
  float size = 0;      // diameter of the meaningful neighbourhood, pixels
  float angle = -1;    // orientation in degrees [0, 360), -1 if not applicable
  float response = 0;  // detector strength (higher is stronger)
  std::int32_t octave = 0;
  friend bool operator==(const Keypoint&, const Keypoint&) = default;
};

// One cue embedded in the descriptors (paper sec. III; formats/cues.md).
struct CueLayout {
  std::string name;             // cue kind, e.g. "kc", "label", "depth", "column"
  std::string spec;             // the spec string that made it, e.g. "kc:9x9,weight=16"
  std::uint32_t bits = 0;       // length of one copy of the cue string
  std::uint32_t weight = 1;     // lambda: number of copies (append) or multiplier (weighted)
  std::string mode = "append";  // "append": copies inside the descriptor; "weighted": once in cue bits
  std::uint32_t offset = 0;     // bit offset of the first copy in the descriptor (append) or cue bits
  nlohmann::json params = nlohmann::json::object();  // cue-specific parameters
  friend bool operator==(const CueLayout&, const CueLayout&) = default;
};

// One tool run that produced or transformed the set.
struct ProvenanceEntry {
  std::string program;
  std::string version;
  std::vector<std::string> argv;
  std::string time;                                   // UTC, ISO 8601 (2026-12-13T09:30:00Z)
  nlohmann::json details = nlohmann::json::object();  // tool-specific facts (skipped images, ...)
  friend bool operator==(const ProvenanceEntry&, const ProvenanceEntry&) = default;
};

struct Header {
  std::string descriptor;             // descriptor type, e.g. "orb", "brief", "brisk"
  std::uint32_t descriptor_bits = 0;  // width of the stored descriptor strings (base + appended cues)
  std::uint32_t base_bits = 0;        // width of the descriptor before any cue was appended
  std::vector<CueLayout> cues;
  std::uint32_t cue_bits = 0;           // width of the separately stored cue strings (weighted mode), 0 if none
  std::vector<std::string> cue_values;  // names of the per-keypoint cue value channels
  nlohmann::json extractor = nlohmann::json::object();  // extractor parameters
  std::vector<ProvenanceEntry> history;
  friend bool operator==(const Header&, const Header&) = default;

  // Hamming length of the augmented descriptor: descriptor_bits + sum of weight * bits over the
  // weighted-mode cues. The paper's threshold is 10% of this.
  std::uint64_t augmented_bits() const;
  // Descriptor layout equality as the search methods need it: type, widths and cue layout.
  bool same_layout(const Header& other) const;
  // Human-readable layout, e.g. "orb 256+kc(16x16 append) bits=512".
  std::string layout_string() const;
};

// Throws FormatError naming `what` if the header is inconsistent (widths, cue offsets, names).
void validate(const Header& header, const std::string& what);

nlohmann::json to_json(const Header& header);
// One provenance entry as JSON: program, version, argv, time and details; the one writer of the entry
// (descriptor-set headers, the ranking's history, the metrics' provenance, classes.json's history).
// kIfAny leaves `details` out when it is empty: the metrics (formats/metrics.md) and classes.json
// (formats/classes.md) entries have none.
enum class Details { kAlways, kIfAny };
nlohmann::json to_json(const ProvenanceEntry& entry, Details details = Details::kAlways);
// Reads one entry (`details` may be absent: an empty object). Throws FormatError("<what>: <field>.<key>: ...").
ProvenanceEntry provenance_from_json(const nlohmann::json& entry, const std::string& what, const std::string& field);
// Throws FormatError naming `what` (the file) and the offending field.
Header header_from_json(const nlohmann::json& j, const std::string& what);

struct ImageRecord {
  std::uint64_t id = 0;
  std::string name;  // the image path as given to the extractor (no tab, CR, LF, NUL)
  std::uint32_t width = 0;
  std::uint32_t height = 0;
  std::vector<Keypoint> keypoints;
  BitMatrix descriptors;          // keypoints.size() rows of header.descriptor_bits
  std::vector<float> cue_values;  // keypoints.size() x header.cue_values.size(), row-major
  BitMatrix cue_bits;             // keypoints.size() rows of header.cue_bits (0 rows if cue_bits == 0)
  friend bool operator==(const ImageRecord&, const ImageRecord&) = default;

  std::size_t size() const { return keypoints.size(); }
  // An empty record with matrices of the widths the header declares.
  static ImageRecord empty_for(const Header& header);
};

// Throws FormatError naming `what` (file and record) if the record disagrees with the header:
// matrix widths and row counts, cue value count, non-finite keypoint fields or cue values.
void validate(const ImageRecord& record, const Header& header, const std::string& what);

// A whole set in memory (small sets, tests). Tools stream records instead.
struct DescriptorSet {
  Header header;
  std::vector<ImageRecord> images;
  friend bool operator==(const DescriptorSet&, const DescriptorSet&) = default;
};

}  // namespace vpr

// A folder of label maps as vpr-segment writes it (formats/classes.md): where each image's map goes
// (DIR/{dir}/{stem}.png, the pattern vpr-augment's map= expands, formats/cues.md sec. 5) and the
// folder's classes.json, which says what the maps are.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>

namespace vpr::segment {

// "DIR/{dir}/{stem}.png": the map pattern of folder `dir` (formats/classes.md sec. 2).
std::string map_pattern(const std::string& dir);
// The map of one image name: DIR/{dir}/{stem}.png expanded ({dir} is "." for a name without a folder).
std::string map_path(const std::string& dir, const std::string& name);
// The maps of `names`, in order. UsageError for a name with a '..' component (its map would be outside
// `dir`) and for two names that would share a map.
std::vector<std::string> map_paths(const std::string& dir, const std::vector<std::string>& names);
// The cue spec that reads the maps: "label:N,map=DIR/{dir}/{stem}.png".
std::string label_cue(unsigned classes, const std::string& dir);

struct SkippedImage {
  std::string name, error;
  friend bool operator==(const SkippedImage&, const SkippedImage&) = default;
};

// classes.json, formats/classes.md sec. 3.
struct LabelMaps {
  unsigned classes = 0;            // 2..256
  std::vector<std::string> names;  // one per class
  std::string labeller;            // "builtin", "onnx"
  nlohmann::json parameters = nlohmann::json::object();
  std::string pattern, cue;              // map_pattern(DIR), label_cue(classes, DIR)
  std::uint64_t images = 0;              // maps written, at least 1
  std::vector<SkippedImage> skipped;     // unreadable images left out
  std::vector<ProvenanceEntry> history;  // the run (none with --no-history)
};

inline constexpr FormatVersion kClassesVersion{1, 0};

// The rules of formats/classes.md sec. 3; FormatError("<what>: <field>: <problem>").
void validate(const LabelMaps& maps, const std::string& what);
// The document, checked first (a LabelMaps that breaks the rules is a FormatError, never written).
nlohmann::json to_json(const LabelMaps& maps);
// The text of DIR/classes.json: to_json(maps), indented by 2, with a final newline.
std::string classes_text(const LabelMaps& maps);
// Reads a document; `what` names it in messages. A document of a newer major version is a VersionError.
LabelMaps label_maps_from_json(const nlohmann::json& j, const std::string& what);
// Reads and checks DIR/classes.json (IoError if unreadable, FormatError naming the file and field).
LabelMaps read_classes(const std::string& path);

}  // namespace vpr::segment

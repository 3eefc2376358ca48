// Cue specs: the grammar NAME[:ARG][,key=value...] of formats/cues.md sec. 2, parsed and validated.
// Parsing never touches the file system (maps and tables are read by the augmenter); every error is
// a UsageError naming the spec and the offending part.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/params.hpp>

namespace vpr::cues {

// The kinds of cue (paper sec. III): keypoint coordinates, a selector from a label map, a continuous
// value from a depth map, per-image continuous values from a table.
enum class CueKind { kc, label, depth, column };
std::string to_string(CueKind kind);  // "kc", "label", "depth", "column"

// How a cue is stored (formats/cues.md sec. 4).
enum class Mode { append, weighted };
std::string to_string(Mode mode);  // "append", "weighted"
// Parses "append" or "weighted"; throws UsageError naming `what`.
Mode parse_mode(const std::string& text, const std::string& what);

// Limits (formats/cues.md sec. 2): interval and class counts per dimension.
inline constexpr std::uint32_t kMaxIntervals = 65536;
inline constexpr std::uint32_t kMaxClasses = 65536;

struct CueSpec {
  std::string text;  // the spec as given
  CueKind kind = CueKind::kc;
  std::string name;                     // layout name: name=... or the kind
  std::optional<std::uint32_t> weight;  // weight=..., else the tool's default
  std::optional<Mode> mode;             // mode=..., else the tool's default

  // kc:UxV
  std::uint32_t u_intervals = 0;
  std::uint32_t v_intervals = 0;
  // label:N
  std::uint32_t classes = 0;
  // label and depth: map=PATTERN, or values=CHANNEL (an input cue value channel; default: `name`)
  std::string map;
  std::string values;
  // depth:I (intervals[0], min[0], max[0]) and column:A+B (one entry per column)
  std::vector<std::string> columns;
  std::vector<std::uint32_t> intervals;
  std::vector<double> min, max;
  double scale = 1.0;  // depth: map value x scale
  // column: table=FILE, key=PATTERN (the row key derived from the image name)
  std::string table;
  std::string key = "{path}";

  // Length of one copy of the cue string in bits (formats/cues.md sec. 3).
  std::uint32_t bits() const;
  // The cue-specific parameters recorded in the header's layout entry.
  nlohmann::json params() const;
  // The spec with the effective weight and mode spelled out (what the header records): the text as
  // given, plus ",weight=W" if it had none, plus ",mode=weighted" if the mode came from the default.
  std::string canonical(std::uint32_t effective_weight, Mode effective_mode) const;
};

// A kind of cue with its parameters (core/params.hpp), the positional argument first: the key of
// that one is its placeholder ("UxV", "N", "I", "A+B").
struct CueKindInfo {
  std::string name;
  CueKind kind;
  std::string summary;  // one line for --help
  std::vector<Param> params;
};
// Every kind, in the order --help lists them.
const std::vector<CueKindInfo>& cue_kinds();
// Every kind, its summary and its parameters, one line each, for vpr-augment --help.
std::string cues_help();

// Parses one --cue argument. Throws UsageError ("--cue 'kc:9': ...") for bad syntax, unknown cue
// kinds or keys, missing or repeated keys, and values out of their ranges.
CueSpec parse_cue_spec(const std::string& text);

}  // namespace vpr::cues

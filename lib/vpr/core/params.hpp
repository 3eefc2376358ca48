// The one parameter layer of spec strings on the command line: cues (`kc:9x9,weight=16`),
// descriptors (`brief:bits=512`), search methods (`hbst:leaf=50,delta=0.1`).
//
// A spec string is NAME[:ARG][,key=value...] (parse_spec). What NAME accepts is a table of Params:
// key, type, range, default and one line of help, the positional ARG declared like the rest.
// parse_params checks a spec against its table and gives complete, checked values as a JSON object
// (the form search methods store in index files; check_params re-checks stored values), and
// params_help lists a table for --help. Every error reads alike, whichever tool and spec:
//   --method 'hbst:leaf=0': hbst: leaf=0: must be in [1, 1000000000]
//   --cue 'kc:9x9,weight=-1': kc: weight=-1: must not be negative
//   --descriptor 'brief:size=3': brief: unknown parameter 'size' (its parameters are bits)
// Numbers are read with vpr::parse_number (core/number.hpp): integers are decimal digits only.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vpr {

// NAME[:ITEM][,ITEM...]: every ITEM is key=value, except that the first one after the colon may be
// a positional argument (anything without '='): `kc:9x9,weight=16` has arg "9x9"; `brief:bits=512`
// has none. A colon only counts before the first comma, so values may contain colons.
struct Spec {
  std::string name;
  std::optional<std::string> arg;  // engaged (maybe empty) when a positional argument was given
  std::map<std::string, std::string> params;
};

// Throws UsageError("<what>: ...") for an empty name, an item that is not key=value, or a key given
// twice.
Spec parse_spec(const std::string& text, const std::string& what);

// Splits s at every sep ("a,,b" -> {"a", "", "b"}; "" -> {""}).
std::vector<std::string> split(const std::string& s, char sep);
// The items with `sep` between them ({"a", "b"} -> "a, b"), for lists in messages and help.
std::string join(const std::vector<std::string>& items, const std::string& sep = ", ");

inline constexpr double kUnbounded = std::numeric_limits<double>::infinity();
// The largest seed (--seed, a method's `seed=`): 2^53-1, the largest integer that every JSON reader
// keeps exactly.
inline constexpr std::uint64_t kMaxSeed = (std::uint64_t{1} << 53) - 1;

struct Param {
  // integer: a whole number (JSON integer); real: a finite number; both within [min, max] (min
  // exclusive if min_exclusive; +-kUnbounded for no bound). choice: one of `choices`. text: any
  // string, non-empty unless the default is empty; path: the same, naming a file or a path pattern.
  enum class Type { integer, real, choice, text, path };
  // Given: `fallback` (the default) when absent; required: the spec must give it; optional: absent
  // stays absent (the tool supplies a default, e.g. a cue's weight from --weight).
  enum class Need { fallback, required, optional };
  std::string key;
  Type type = Type::integer;
  double fallback = 0;  // default of integer and real
  double min = 0;
  double max = 0;
  bool min_exclusive = false;
  std::string help;
  // choice: the accepted values; integer: words it takes besides numbers (`auto`), kept as strings
  std::vector<std::string> choices;
  std::string text_fallback;  // default of choice, text and path; of an integer: one of its words, if any
  Need need = Need::fallback;
  bool positional = false;  // the ARG of NAME:ARG (`label:12`), at most one per table
  char list = 0;            // a list of values of `type` separated by this ('x': `intervals=4x8`): a JSON array
  // A number parameter added to a stored format later: the value a stored file without it (written
  // before it existed) reads with, so that the file keeps the behaviour it was written with; unset:
  // the default, as for a spec.
  std::optional<double> stored_absent = std::nullopt;
};

// Parses `spec` against `table` into a JSON object: every parameter given, checked; every absent
// one with a default; a required one missing, an unknown key, a positional argument the table does
// not declare (or a missing one) and every bad value throw UsageError "<what>: <name>: ...".
nlohmann::json parse_params(const Spec& spec, const std::vector<Param>& table, const std::string& what);

// Checks stored parameters (an index file's JSON) against `table` and fills defaults; throws
// FormatError "<what>: parameter <key> <why>" (the wording formats/examples/index names).
nlohmann::json check_params(const std::vector<Param>& table, const nlohmann::json& stored, const std::string& what);

// "hbst:leaf=50,delta=0.1", "kc:UxV,weight=W" or "label:N,map=PATTERN": name with every parameter
// that has a default (or is required), for one-line listings.
std::string params_synopsis(const std::string& name, const std::vector<Param>& table);
// One line per parameter for --help: "    leaf=50  integer in [1, 1000000000]: a leaf with ...".
std::string params_help(const std::vector<Param>& table, const std::string& indent = "      ");

}  // namespace vpr

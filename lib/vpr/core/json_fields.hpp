// Typed fields of the JSON documents our formats hold (descriptor-set headers, classes.json): each
// getter throws FormatError("<what>: <path><key>: <problem>"), naming the file or record in `what`
// and the field by its dotted path ("cues[2].", "history[0].").
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace vpr::json_fields {

// The deepest nesting of arrays and objects in a JSON document a vpr reader accepts (formats/README.md,
// "JSON"): a descriptor-set header, a ranking's metadata object, classes.json. nlohmann's parser does
// not recurse, but copying, comparing and printing a value do, one stack frame per level: 150,000
// levels (300 KB of '[') overflow an 8 MiB stack. The tools' documents nest about 6 levels; Python's json
// module stops near 1000. A document that holds a header one level down (the text encoding's preamble
// line, an index file's header with its `layout`) may nest one level more, so that every header a
// reader accepts can be written in every encoding and indexed.
inline constexpr std::size_t kMaxDepth = 128;

// The one JSON document in `text`. Nesting deeper than `max_depth` throws
// FormatError("<what>: JSON nested deeper than 128 levels (at byte N; ...)") before nlohmann parses;
// the scan is O(n), without recursion, and skips strings (with their escapes). A syntax error throws
// nlohmann::json::exception, which the caller words for its format (a truncated line, a header).
nlohmann::json parse(std::string_view text, const std::string& what, std::size_t max_depth = kMaxDepth);

// `j` as j.dump(2) prints it down to `levels` levels of nesting, and each value below them compact on
// its line. For outputs that hold values copied from inputs (a ranking's metadata in the metrics):
// dump(2) gives each line two spaces per level, so 40 KB nested 128 levels deep print as 4 MB;
// compact below a few levels, the text stays within a few times the value's compact size.
std::string dump_indented(const nlohmann::json& j, int levels);

[[noreturn]] void fail(const std::string& what, const std::string& field, const std::string& msg);
// The value of `key`; "missing" if there is none.
const nlohmann::json& require(const nlohmann::json& j, const char* key, const std::string& what,
                              const std::string& path);
std::string get_string(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path);
std::uint32_t get_u32(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path);
// An absent key gives an empty object.
nlohmann::json get_object(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path);
const nlohmann::json& get_array(const nlohmann::json& j, const char* key, const std::string& what,
                                const std::string& path);
// An array of strings ("<path><key>[i]: expected a string").
std::vector<std::string> get_strings(const nlohmann::json& j, const char* key, const std::string& what,
                                     const std::string& path);

}  // namespace vpr::json_fields

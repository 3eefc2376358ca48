// Typed fields of the JSON documents our formats hold (descriptor-set headers, classes.json): each
// getter throws FormatError("<what>: <path><key>: <problem>"), naming the file or record in `what`
// and the field by its dotted path ("cues[2].", "history[0].").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vpr::json_fields {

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

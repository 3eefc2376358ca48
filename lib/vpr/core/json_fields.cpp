// Implements json_fields.hpp.
#include <vpr/core/json_fields.hpp>

#include <vpr/core/error.hpp>

namespace vpr::json_fields {

nlohmann::json parse(std::string_view text, const std::string& what, std::size_t max_depth) {
  std::size_t depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth)
        throw FormatError(what + ": JSON nested deeper than " + std::to_string(max_depth) + " levels (at byte " +
                          std::to_string(i) + "; formats/README.md, \"JSON\")");
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return nlohmann::json::parse(text);
}

namespace {

void dump_to(std::string& out, const nlohmann::json& j, int level, int levels) {
  if (!j.is_structured() || j.empty() || level >= levels) {
    out += j.dump();
    return;
  }
  const bool object = j.is_object();
  out += object ? "{\n" : "[\n";
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it != j.begin()) out += ",\n";
    out.append(2 * static_cast<std::size_t>(level + 1), ' ');
    if (object) {
      out += nlohmann::json(it.key()).dump();
      out += ": ";
    }
    dump_to(out, *it, level + 1, levels);
  }
  out += '\n';
  out.append(2 * static_cast<std::size_t>(level), ' ');
  out += object ? '}' : ']';
}

}  // namespace

std::string dump_indented(const nlohmann::json& j, int levels) {
  std::string out;
  dump_to(out, j, 0, levels);
  return out;
}

[[noreturn]] void fail(const std::string& what, const std::string& field, const std::string& msg) {
  throw FormatError(what + ": " + field + ": " + msg);
}

const nlohmann::json& require(const nlohmann::json& j, const char* key, const std::string& what,
                              const std::string& path) {
  auto it = j.find(key);
  if (it == j.end()) fail(what, path + key, "missing");
  return *it;
}

std::string get_string(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path) {
  const auto& v = require(j, key, what, path);
  if (!v.is_string()) fail(what, path + key, "expected a string, found " + std::string(v.type_name()));
  return v.get<std::string>();
}

std::uint32_t get_u32(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path) {
  const auto& v = require(j, key, what, path);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0))
    fail(what, path + key, "expected a non-negative integer, found " + v.dump());
  const auto value = v.get<std::uint64_t>();
  if (value > 0xFFFFFFFFULL) fail(what, path + key, "value " + std::to_string(value) + " is out of range");
  return static_cast<std::uint32_t>(value);
}

nlohmann::json get_object(const nlohmann::json& j, const char* key, const std::string& what, const std::string& path) {
  auto it = j.find(key);
  if (it == j.end()) return nlohmann::json::object();
  if (!it->is_object()) fail(what, path + key, "expected an object, found " + std::string(it->type_name()));
  return *it;
}

const nlohmann::json& get_array(const nlohmann::json& j, const char* key, const std::string& what,
                                const std::string& path) {
  const auto& v = require(j, key, what, path);
  if (!v.is_array()) fail(what, path + key, "expected an array, found " + std::string(v.type_name()));
  return v;
}

std::vector<std::string> get_strings(const nlohmann::json& j, const char* key, const std::string& what,
                                     const std::string& path) {
  const auto& v = get_array(j, key, what, path);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!v[i].is_string()) fail(what, path + key + "[" + std::to_string(i) + "]", "expected a string");
    out.push_back(v[i].get<std::string>());
  }
  return out;
}

}  // namespace vpr::json_fields

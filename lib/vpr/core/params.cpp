#include <vpr/core/params.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/core/number.hpp>

namespace vpr {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::size_t at = 0;
  for (;;) {
    const auto pos = s.find(sep, at);
    out.push_back(s.substr(at, pos == std::string::npos ? std::string::npos : pos - at));
    if (pos == std::string::npos) return out;
    at = pos + 1;
  }
}

std::string join(const std::vector<std::string>& items, const std::string& sep) {
  std::string s;
  for (std::size_t i = 0; i < items.size(); ++i) s += (i == 0 ? "" : sep) + items[i];
  return s;
}

Spec parse_spec(const std::string& text, const std::string& what) {
  const auto comma = text.find(',');
  const std::string head = text.substr(0, comma);
  const auto colon = head.find(':');
  Spec spec;
  spec.name = head.substr(0, colon);
  if (spec.name.empty()) throw UsageError(what + ": empty name (expected NAME[:ARG][,key=value...])");
  std::vector<std::string> items;
  if (colon != std::string::npos) items.push_back(head.substr(colon + 1));
  if (comma != std::string::npos)
    for (auto& item : split(text.substr(comma + 1), ',')) items.push_back(std::move(item));
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string& item = items[i];
    const auto eq = item.find('=');
    if (i == 0 && colon != std::string::npos && eq == std::string::npos) {
      spec.arg = item;
      continue;
    }
    if (eq == std::string::npos || eq == 0) throw UsageError(what + ": '" + item + "' is not key=value");
    if (!spec.params.emplace(item.substr(0, eq), item.substr(eq + 1)).second)
      throw UsageError(what + ": '" + item.substr(0, eq) + "' is given twice");
  }
  return spec;
}

namespace {

std::string number_text(double v, Param::Type type) {
  if (v == kUnbounded) return "inf";
  if (v == -kUnbounded) return "-inf";
  if (type == Param::Type::integer) return std::to_string(static_cast<long long>(v));
  std::ostringstream s;
  s << v;
  return s.str();
}

bool is_number(Param::Type t) { return t == Param::Type::integer || t == Param::Type::real; }

// "in [1, 1000000000]", ">= 1", "> 0", or "" for a number without bounds.
std::string range_text(const Param& p) {
  const bool low = p.min != -kUnbounded, high = p.max != kUnbounded;
  if (low && high)
    return "in " + std::string(p.min_exclusive ? "(" : "[") + number_text(p.min, p.type) + ", " +
           number_text(p.max, p.type) + "]";
  if (low) return (p.min_exclusive ? "> " : ">= ") + number_text(p.min, p.type);
  if (high) return "<= " + number_text(p.max, p.type);
  return "";
}

// Why v is outside p's range, or "".
std::string range_problem(const Param& p, double v) {
  const bool below = v < p.min || (p.min_exclusive && v == p.min);
  if (!below && v <= p.max) return "";
  if (below && v < 0 && p.min == 0 && !p.min_exclusive) return "must not be negative";
  if (below && p.min == 0 && p.max == kUnbounded) return "must be positive";
  return "must be " + range_text(p);
}

// One value of p's type (one element of a list), or the reason it is not one.
std::string check_scalar(const Param& p, const std::string& text, nlohmann::json& value) {
  switch (p.type) {
    case Param::Type::integer: {
      if (std::find(p.choices.begin(), p.choices.end(), text) != p.choices.end()) {  // a word it also takes
        value = text;
        return "";
      }
      const auto v = parse_number<std::int64_t>(text);
      if (!v) return number_problem<std::int64_t>(text);
      value = *v;
      return range_problem(p, static_cast<double>(*v));
    }
    case Param::Type::real: {
      const auto v = parse_number<double>(text);
      if (!v) return number_problem<double>(text);
      value = *v;
      return range_problem(p, *v);
    }
    case Param::Type::choice:
      value = text;
      if (std::find(p.choices.begin(), p.choices.end(), text) == p.choices.end())
        return "is not one of " + join(p.choices);
      return "";
    case Param::Type::text:
    case Param::Type::path:
      value = text;
      if (text.empty() && !p.text_fallback.empty()) return "must not be empty";
      return "";
  }
  return "";
}

// The value of p given as `text` (a list if p.list), or the reason it is not one.
std::string check_text(const Param& p, const std::string& text, nlohmann::json& value) {
  if (!p.list) return check_scalar(p, text, value);
  value = nlohmann::json::array();
  for (const auto& part : split(text, p.list)) {
    nlohmann::json v;
    const std::string why = check_scalar(p, part, v);
    if (!why.empty()) return "'" + part + "' " + why;
    value.push_back(std::move(v));
  }
  return "";
}

nlohmann::json default_value(const Param& p) {
  if (!p.text_fallback.empty()) return p.text_fallback;  // a choice, text, or the word of an integer
  if (p.type == Param::Type::integer) return static_cast<std::int64_t>(p.fallback);
  if (p.type == Param::Type::real) return p.fallback;
  return p.text_fallback;
}

std::string default_text(const Param& p) {
  return is_number(p.type) && p.text_fallback.empty() ? number_text(p.fallback, p.type) : p.text_fallback;
}

std::string known_params(const std::vector<Param>& table) {
  std::vector<std::string> keys;
  for (const Param& p : table)
    if (!p.positional) keys.push_back(p.key);
  if (keys.empty()) return "it takes no parameters";
  return "its parameters are " + join(keys);
}

const Param* positional_of(const std::vector<Param>& table) {
  for (const Param& p : table)
    if (p.positional) return &p;
  return nullptr;
}

// "integer in [1, 10]", "one of tfidf, tf", "path", with "list ('x'-separated) of" for lists.
std::string type_text(const Param& p) {
  std::string t;
  switch (p.type) {
    case Param::Type::integer:
      t = "integer";
      break;
    case Param::Type::real:
      t = "number";
      break;
    case Param::Type::choice:
      t = "one of " + join(p.choices);
      break;
    case Param::Type::text:
      t = "text";
      break;
    case Param::Type::path:
      t = "path";
      break;
  }
  if (is_number(p.type)) {
    const std::string range = range_text(p);
    if (!range.empty()) t += " " + range;
    if (!p.choices.empty()) t += ", or " + join(p.choices);
  }
  if (p.list)
    t = t + ", or " + (p.type == Param::Type::integer ? "integers" : "values") + " separated by '" + p.list + "'";
  return t;
}

// What `key=` shows in a synopsis: the default, or a placeholder for the type.
std::string placeholder(const Param& p) {
  if (p.need == Param::Need::fallback) return default_text(p);
  switch (p.type) {
    case Param::Type::integer:
      return "N";
    case Param::Type::real:
      return "X";
    case Param::Type::choice: {
      std::string all;
      for (const auto& c : p.choices) all += (all.empty() ? "" : "|") + c;
      return all;
    }
    case Param::Type::text:
      return "TEXT";
    case Param::Type::path:
      return "PATH";
  }
  return "";
}

}  // namespace

nlohmann::json parse_params(const Spec& spec, const std::vector<Param>& table, const std::string& what) {
  const std::string where = what + ": " + spec.name;
  nlohmann::json out = nlohmann::json::object();
  const Param* pos = positional_of(table);
  if (spec.arg && !pos) throw UsageError(where + ": '" + *spec.arg + "' is not key=value; " + known_params(table));
  if (pos) {
    if (!spec.arg || spec.arg->empty()) {
      if (pos->need == Param::Need::required) throw UsageError(where + " needs " + pos->help);
      if (pos->need == Param::Need::fallback) out[pos->key] = default_value(*pos);
    } else {
      nlohmann::json v;
      const std::string why = check_text(*pos, *spec.arg, v);
      if (!why.empty()) throw UsageError(where + ": " + pos->key + " " + *spec.arg + ": " + why);
      out[pos->key] = std::move(v);
    }
  }
  for (const auto& item : spec.params) {
    const std::string& key = item.first;
    const std::string& value = item.second;
    const Param* p = nullptr;
    for (const Param& q : table)
      if (!q.positional && q.key == key) p = &q;
    if (p == nullptr) throw UsageError(where + ": unknown parameter '" + key + "' (" + known_params(table) + ")");
    nlohmann::json v;
    const std::string why = check_text(*p, value, v);
    if (!why.empty()) throw UsageError(where + ": " + key + "=" + value + ": " + why);
    out[key] = std::move(v);
  }
  for (const Param& p : table) {
    if (p.positional || out.contains(p.key)) continue;
    if (p.need == Param::Need::required) throw UsageError(where + " needs " + p.key + "= (" + p.help + ")");
    if (p.need == Param::Need::fallback) out[p.key] = default_value(p);
  }
  return out;
}

nlohmann::json check_params(const std::vector<Param>& table, const nlohmann::json& stored, const std::string& what) {
  if (!stored.is_object()) throw FormatError(what + ": method parameters are not a JSON object");
  nlohmann::json out = nlohmann::json::object();
  for (const Param& p : table) {
    const auto it = stored.find(p.key);
    if (it == stored.end()) {
      if (p.need == Param::Need::required) throw FormatError(what + ": parameter " + p.key + " is missing");
      if (p.stored_absent)
        out[p.key] = p.type == Param::Type::integer ? nlohmann::json(static_cast<std::int64_t>(*p.stored_absent))
                                                    : nlohmann::json(*p.stored_absent);
      else if (p.need == Param::Need::fallback)
        out[p.key] = default_value(p);
      continue;
    }
    const nlohmann::json& v = *it;
    // Stored values read as the index format's conformance cases name them: "parameter leaf must be ...".
    const auto fail = [&](const std::string& why) { throw FormatError(what + ": parameter " + p.key + " " + why); };
    const auto check_one = [&](const nlohmann::json& e) -> nlohmann::json {
      if (is_number(p.type)) {
        if (e.is_string() && std::find(p.choices.begin(), p.choices.end(), e.get<std::string>()) != p.choices.end())
          return e;  // a word the number parameter also takes
        if (!e.is_number()) fail("is not a number");
        const double d = e.get<double>();
        if (!std::isfinite(d)) fail("is not a finite number");
        if (p.type == Param::Type::integer && d != std::floor(d)) fail("must be an integer");
        const std::string why = range_problem(p, d);
        if (!why.empty()) fail(why);
        if (p.type == Param::Type::integer)
          return e.is_number_integer() ? e : nlohmann::json(static_cast<std::int64_t>(d));
        return d;
      }
      if (!e.is_string()) fail("is not a string");
      nlohmann::json value;
      const std::string why = check_scalar(p, e.get<std::string>(), value);
      if (!why.empty()) fail(why);
      return value;
    };
    if (p.list) {
      if (!v.is_array()) fail("is not a list");
      nlohmann::json a = nlohmann::json::array();
      for (const auto& e : v) a.push_back(check_one(e));
      out[p.key] = std::move(a);
    } else {
      out[p.key] = check_one(v);
    }
  }
  return out;
}

std::string params_synopsis(const std::string& name, const std::vector<Param>& table) {
  std::string s = name;
  char sep = ':';
  if (const Param* pos = positional_of(table)) {
    s += sep + pos->key;
    sep = ',';
  }
  for (const Param& p : table) {
    if (p.positional || p.need == Param::Need::optional) continue;
    if (p.need == Param::Need::fallback && !is_number(p.type) && p.text_fallback.empty()) continue;  // an optional file
    s += sep + p.key + "=" + placeholder(p);
    sep = ',';
  }
  return s;
}

std::string params_help(const std::vector<Param>& table, const std::string& indent) {
  std::string s;
  for (const Param& p : table) {
    std::string label = p.positional ? p.key : p.key + "=" + placeholder(p);
    if (label.size() < 18) label.resize(18, ' ');
    std::string note;
    if (p.positional) note = " (the argument after ':')";
    if (p.need == Param::Need::required && !p.positional) note = " (required)";
    if (p.need == Param::Need::optional) note = " (optional)";
    s += indent + label + " " + type_text(p) + note + ": " + p.help + "\n";
  }
  return s;
}

}  // namespace vpr

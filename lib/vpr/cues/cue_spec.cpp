// Implements formats/cues.md sec. 2 (the cue grammar and each cue's parameters).
#include <vpr/cues/cue_spec.hpp>

#include <set>

#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>
#include <vpr/cues/sources.hpp>

namespace vpr::cues {

namespace {

struct Parser {
  const std::string& text;

  [[noreturn]] void fail(const std::string& msg) const { throw UsageError("--cue '" + text + "': " + msg); }

  // A list parameter's values (already checked by the parameter layer), one per column: one value
  // stands for every column.
  template <class T>
  std::vector<T> per_column(const nlohmann::json& values, const std::string& what, std::size_t n) const {
    std::vector<T> out;
    for (const auto& v : values) out.push_back(v.get<T>());
    if (out.size() == 1 && n > 1) out.assign(n, out[0]);
    if (out.size() != n)
      fail(what + ": " + std::to_string(out.size()) + " values for " + std::to_string(n) +
           " columns (give one value, or one per column separated by 'x')");
    return out;
  }
};

bool valid_name(const std::string& name) {
  if (name.empty() || name.size() > 64) return false;
  for (const char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') || (ch >= '0' && ch <= '9') || ch == '_' ||
                    ch == '-' || ch == '.';
    if (!ok) return false;
  }
  return true;
}

}  // namespace

std::string to_string(CueKind kind) {
  switch (kind) {
    case CueKind::kc:
      return "kc";
    case CueKind::label:
      return "label";
    case CueKind::depth:
      return "depth";
    case CueKind::column:
      return "column";
  }
  return "?";
}

std::string to_string(Mode mode) { return mode == Mode::append ? "append" : "weighted"; }

Mode parse_mode(const std::string& text, const std::string& what) {
  if (text == "append") return Mode::append;
  if (text == "weighted") return Mode::weighted;
  throw UsageError(what + ": mode '" + text + "' is neither 'append' nor 'weighted'");
}

const std::vector<CueKindInfo>& cue_kinds() {
  using T = Param::Type;
  using N = Param::Need;
  const auto common = [](std::vector<Param> own) {
    own.push_back({"weight",
                   T::integer,
                   0,
                   0,
                   1U << 20,
                   false,
                   "copies appended, or the multiplier of the cue distance in weighted mode (default: --weight)",
                   {},
                   "",
                   N::optional});
    own.push_back({"mode",
                   T::choice,
                   0,
                   0,
                   0,
                   false,
                   "how the cue is stored (default: --mode)",
                   {"append", "weighted"},
                   "",
                   N::optional});
    own.push_back({"name",
                   T::text,
                   0,
                   0,
                   0,
                   false,
                   "layout name: 1 to 64 letters, digits, '_', '-' or '.' (default: the kind)",
                   {},
                   "",
                   N::optional});
    return own;
  };
  const double intervals = kMaxIntervals, classes = kMaxClasses;
  const Param map{"map",
                  T::path,
                  0,
                  0,
                  0,
                  false,
                  "label or depth map of each image, a path pattern such as labels/{stem}.png",
                  {},
                  "",
                  N::optional};
  const Param values{"values",
                     T::text,
                     0,
                     0,
                     0,
                     false,
                     "the input's cue value channel (when there is no map=; default: the name)",
                     {},
                     "",
                     N::optional};
  static const std::vector<CueKindInfo> all{
      {"kc", CueKind::kc, "keypoint coordinates: U horizontal and V vertical intervals, (U-1)+(V-1) bits",
       common({{"UxV",
                T::integer,
                0,
                1,
                intervals,
                false,
                "the interval counts UxV (horizontal x vertical), e.g. kc:9x9 (the paper's KC-8x8: 8 bits per axis)",
                {},
                "",
                N::required,
                true,
                'x'}})},
      {"label", CueKind::label, "a class from a label map (or channel): N bits, one per class",
       common({{"N",
                T::integer,
                0,
                2,
                classes,
                false,
                "the number of classes N, e.g. label:12",
                {},
                "",
                N::required,
                true},
               map,
               values})},
      {"depth", CueKind::depth, "a value from a depth map (or channel) in [min, max): I intervals, I-1 bits",
       common({{"I",
                T::integer,
                0,
                2,
                intervals,
                false,
                "the number of intervals I, e.g. depth:8,map=...,min=0.5,max=20",
                {},
                "",
                N::required,
                true},
               map,
               values,
               {"min",
                T::real,
                0,
                -kUnbounded,
                kUnbounded,
                false,
                "the lower end of the depth range",
                {},
                "",
                N::required},
               {"max",
                T::real,
                0,
                -kUnbounded,
                kUnbounded,
                false,
                "the upper end of the depth range",
                {},
                "",
                N::required},
               {"scale", T::real, 1, 0, kUnbounded, true, "map value x scale = depth", {}, ""}})},
      {"column", CueKind::column, "per-image values from a table, each column in [min, max) of its intervals",
       common({{"A+B",
                T::text,
                0,
                0,
                0,
                false,
                "the column names, e.g. column:east+north,table=gps.tsv,...",
                {},
                "",
                N::required,
                true,
                '+'},
               {"table", T::path, 0, 0, 0, false, "a TSV or CSV file keyed by image name", {}, "", N::required},
               {"intervals",
                T::integer,
                0,
                1,
                intervals,
                false,
                "interval count (one, or IxJ... per column)",
                {},
                "",
                N::required,
                false,
                'x'},
               {"min",
                T::real,
                0,
                -kUnbounded,
                kUnbounded,
                false,
                "lower end (one value, or AxB... per column)",
                {},
                "",
                N::required,
                false,
                'x'},
               {"max",
                T::real,
                0,
                -kUnbounded,
                kUnbounded,
                false,
                "upper end (one value, or AxB... per column)",
                {},
                "",
                N::required,
                false,
                'x'},
               {"key",
                T::text,
                0,
                0,
                0,
                false,
                "the row key derived from the image name, a path pattern",
                {},
                "{path}"}})},
  };
  return all;
}

std::string cues_help() {
  std::string s = "Cues (-c NAME:ARG[,key=value,...], formats/cues.md):\n";
  for (const CueKindInfo& c : cue_kinds()) {
    s += "  " + params_synopsis(c.name, c.params) + ": " + c.summary + "\n";
    s += params_help(c.params, "      ");
  }
  return s;
}

CueSpec parse_cue_spec(const std::string& text) {
  const Parser p{text};
  CueSpec spec;
  spec.text = text;
  if (text.empty()) p.fail("empty cue spec (expected NAME[:ARG][,key=value...], e.g. kc:9x9,weight=16)");

  // NAME[:ARG][,key=value...] against the kind's table (core/params.hpp): every value is checked
  // there; what remains here is what relates values to each other.
  const std::string where = "--cue '" + text + "'";
  const Spec parsed = parse_spec(text, where);
  const CueKindInfo* info = nullptr;
  for (const CueKindInfo& c : cue_kinds())
    if (c.name == parsed.name) info = &c;
  if (!info) p.fail("unknown cue '" + parsed.name + "' (expected kc, label, depth or column)");
  const nlohmann::json v = parse_params(parsed, info->params, where);
  spec.kind = info->kind;
  const std::string arg = parsed.arg.value_or("");

  if (spec.kind == CueKind::kc) {
    const auto uv = v.at("UxV").get<std::vector<std::uint32_t>>();
    if (uv.size() != 2) p.fail("kc:" + arg + ": expected UxV (horizontal x vertical intervals), e.g. kc:9x9");
    spec.u_intervals = uv[0];
    spec.v_intervals = uv[1];
    if (spec.u_intervals + spec.v_intervals < 3)
      p.fail("kc:1x1 has no bits (U-1 + V-1 = 0); use at least 2 intervals on one axis");
  } else if (spec.kind == CueKind::label) {
    spec.classes = v.at("N").get<std::uint32_t>();
  } else if (spec.kind == CueKind::depth) {
    spec.intervals = {v.at("I").get<std::uint32_t>()};
  } else {
    std::set<std::string> seen;
    for (const auto& c : v.at("A+B").get<std::vector<std::string>>()) {
      if (c.empty()) p.fail("empty column name in '" + arg + "'");
      if (!seen.insert(c).second) p.fail("column '" + c + "' is named twice");
      spec.columns.push_back(c);
    }
  }

  spec.name = to_string(spec.kind);
  if (v.contains("name")) {
    const std::string name = v["name"].get<std::string>();
    if (!valid_name(name)) p.fail("name '" + name + "': use 1 to 64 letters, digits, '_', '-' or '.'");
    spec.name = name;
  }
  if (v.contains("weight")) spec.weight = v["weight"].get<std::uint32_t>();
  if (v.contains("mode")) spec.mode = parse_mode(v["mode"].get<std::string>(), where);

  if (spec.kind == CueKind::label || spec.kind == CueKind::depth) {
    if (v.contains("map")) {
      const std::string map = v["map"].get<std::string>();
      if (map.empty()) p.fail("map= needs a path pattern, e.g. map=labels/{stem}.png");
      try {
        (void)PathPattern(map);
      } catch (const UsageError& e) {
        p.fail(e.what());
      }
      spec.map = map;
    }
    if (v.contains("values")) {
      const std::string values = v["values"].get<std::string>();
      if (!spec.map.empty()) p.fail("give map= or values=, not both");
      if (!valid_name(values))
        p.fail("values '" + values + "': a channel name is 1 to 64 letters, digits, '_', '-' or '.'");
      spec.values = values;
    }
    if (spec.map.empty() && spec.values.empty()) spec.values = spec.name;
  }
  if (spec.kind == CueKind::depth) {
    spec.min = {v.at("min").get<double>()};
    spec.max = {v.at("max").get<double>()};
    if (!(spec.min[0] < spec.max[0])) p.fail("min must be less than max");
    spec.scale = v.at("scale").get<double>();
  }
  if (spec.kind == CueKind::column) {
    const std::size_t n = spec.columns.size();
    spec.table = v.at("table").get<std::string>();
    if (spec.table.empty()) p.fail("table= needs a file name");
    spec.intervals = p.per_column<std::uint32_t>(v.at("intervals"), "intervals", n);
    spec.min = p.per_column<double>(v.at("min"), "min", n);
    spec.max = p.per_column<double>(v.at("max"), "max", n);
    for (std::size_t k = 0; k < n; ++k)
      if (!(spec.min[k] < spec.max[k])) p.fail("column '" + spec.columns[k] + "': min must be less than max");
    spec.key = v.at("key").get<std::string>();
    try {
      (void)PathPattern(spec.key);
    } catch (const UsageError& e) {
      p.fail(e.what());
    }
    if (spec.bits() == 0) p.fail("every column has 1 interval: the cue has no bits");
  }
  return spec;
}

std::uint32_t CueSpec::bits() const {
  switch (kind) {
    case CueKind::kc:
      return (u_intervals - 1) + (v_intervals - 1);
    case CueKind::label:
      return classes;
    case CueKind::depth:
    case CueKind::column: {
      std::uint32_t total = 0;
      for (const auto i : intervals) total += i - 1;
      return total;
    }
  }
  return 0;
}

nlohmann::json CueSpec::params() const {
  nlohmann::json j = nlohmann::json::object();
  switch (kind) {
    case CueKind::kc:
      j["u"] = u_intervals;
      j["v"] = v_intervals;
      break;
    case CueKind::label:
      j["classes"] = classes;
      if (map.empty())
        j["values"] = values;
      else
        j["map"] = map;
      break;
    case CueKind::depth:
      j["intervals"] = intervals[0];
      if (map.empty())
        j["values"] = values;
      else
        j["map"] = map;
      j["min"] = min[0];
      j["max"] = max[0];
      j["scale"] = scale;
      break;
    case CueKind::column:
      j["columns"] = columns;
      j["table"] = table;
      j["key"] = key;
      j["intervals"] = intervals;
      j["min"] = min;
      j["max"] = max;
      break;
  }
  return j;
}

std::string CueSpec::canonical(std::uint32_t effective_weight, Mode effective_mode) const {
  std::string out = text;
  if (!weight) out += ",weight=" + std::to_string(effective_weight);
  if (!mode && effective_mode == Mode::weighted) out += ",mode=weighted";
  return out;
}

}  // namespace vpr::cues

// Implements formats/classes.md: the map paths of a label-map folder and its classes.json.
#include <vpr/segment/label_maps.hpp>

#include <filesystem>
#include <map>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::segment {

namespace fs = std::filesystem;
using namespace json_fields;

std::string map_pattern(const std::string& dir) { return dir + "/{dir}/{stem}.png"; }

std::string map_path(const std::string& dir, const std::string& name) {
  const fs::path p(name);
  const std::string parent = p.parent_path().string();
  return dir + "/" + (parent.empty() ? std::string(".") : parent) + "/" + p.stem().string() + ".png";
}

std::vector<std::string> map_paths(const std::string& dir, const std::vector<std::string>& names) {
  std::vector<std::string> paths;
  std::map<std::string, std::string> seen;  // map -> the image that gets it
  for (const auto& name : names) {
    for (const auto& part : fs::path(name))
      if (part == "..")
        throw UsageError("image '" + name + "': a name with '..' would put its map outside " + dir +
                         " (give names relative to a folder above the images, e.g. with --list)");
    paths.push_back(map_path(dir, name));
    const auto [it, fresh] = seen.emplace(paths.back(), name);
    if (!fresh)
      throw UsageError("images '" + it->second + "' and '" + name + "' would both get the map " + paths.back());
  }
  return paths;
}

std::string label_cue(unsigned classes, const std::string& dir) {
  return "label:" + std::to_string(classes) + ",map=" + map_pattern(dir);
}

void validate(const LabelMaps& m, const std::string& what) {
  if (m.classes < 2 || m.classes > 256) fail(what, "classes", std::to_string(m.classes) + " is not in 2..256");
  if (m.names.size() != m.classes)
    fail(what, "names", std::to_string(m.names.size()) + " names for " + std::to_string(m.classes) + " classes");
  if (m.labeller.empty()) fail(what, "labeller", "empty");
  if (!m.parameters.is_object()) fail(what, "parameters", "expected an object");
  const std::string suffix = "/{dir}/{stem}.png";
  if (m.pattern.size() <= suffix.size() ||
      m.pattern.compare(m.pattern.size() - suffix.size(), suffix.size(), suffix) != 0)
    fail(what, "pattern", "'" + m.pattern + "' is not DIR/{dir}/{stem}.png");
  const std::string dir = m.pattern.substr(0, m.pattern.size() - suffix.size());
  if (m.cue != label_cue(m.classes, dir))
    fail(what, "cue", "'" + m.cue + "' is not '" + label_cue(m.classes, dir) + "'");
  if (m.images == 0) fail(what, "images", "0: a folder of label maps holds at least one");
  for (std::size_t i = 0; i < m.history.size(); ++i)
    if (m.history[i].program.empty()) fail(what, "history[" + std::to_string(i) + "].program", "empty");
}

nlohmann::json to_json(const LabelMaps& m) {
  validate(m, "classes.json");
  nlohmann::json skipped = nlohmann::json::array();
  for (const auto& s : m.skipped) skipped.push_back({{"name", s.name}, {"error", s.error}});
  nlohmann::json j = {
      {"format", "vpr-classes"}, {"version", kClassesVersion.str()}, {"classes", m.classes}, {"names", m.names},
      {"labeller", m.labeller},  {"parameters", m.parameters},       {"pattern", m.pattern}, {"cue", m.cue},
      {"images", m.images},      {"skipped", std::move(skipped)}};
  if (!m.history.empty()) {
    j["history"] = nlohmann::json::array();
    for (const auto& e : m.history) j["history"].push_back(to_json(e, Details::kIfAny));
  }
  return j;
}

std::string classes_text(const LabelMaps& maps) { return to_json(maps).dump(2) + "\n"; }

LabelMaps label_maps_from_json(const nlohmann::json& j, const std::string& what) {
  if (!j.is_object()) fail(what, "document", "expected a JSON object, found " + std::string(j.type_name()));
  if (get_string(j, "format", what, "") != "vpr-classes") fail(what, "format", "expected \"vpr-classes\"");
  const std::string version = get_string(j, "version", what, "");
  const auto v = parse_format_version(version);
  if (!v) fail(what, "version", "'" + version + "' is not MAJOR.MINOR");
  if (v->major != kClassesVersion.major)
    throw VersionError(what + ": format version " + v->str() + " is not readable by this program (" +
                       kClassesVersion.str() + ")" + (v->major > kClassesVersion.major ? "; upgrade vpr-cues" : ""));
  LabelMaps m;
  m.classes = get_u32(j, "classes", what, "");
  m.names = get_strings(j, "names", what, "");
  m.labeller = get_string(j, "labeller", what, "");
  m.parameters = get_object(j, "parameters", what, "");
  m.pattern = get_string(j, "pattern", what, "");
  m.cue = get_string(j, "cue", what, "");
  m.images = get_u32(j, "images", what, "");
  const auto& skipped = get_array(j, "skipped", what, "");
  for (std::size_t i = 0; i < skipped.size(); ++i) {
    const std::string path = "skipped[" + std::to_string(i) + "].";
    if (!skipped[i].is_object()) fail(what, path.substr(0, path.size() - 1), "expected an object");
    m.skipped.push_back({get_string(skipped[i], "name", what, path), get_string(skipped[i], "error", what, path)});
  }
  if (j.contains("history")) {
    const auto& history = get_array(j, "history", what, "");
    for (std::size_t i = 0; i < history.size(); ++i)
      m.history.push_back(provenance_from_json(history[i], what, "history[" + std::to_string(i) + "]"));
  }
  validate(m, what);
  return m;
}

LabelMaps read_classes(const std::string& path) {
  io::ByteSource src(path);
  const auto bytes = src.read_all();
  nlohmann::json j;
  try {
    j = json_fields::parse(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), src.name());
  } catch (const nlohmann::json::exception&) {
    throw FormatError(src.name() + ": not a JSON document");
  }
  return label_maps_from_json(j, src.name());
}

}  // namespace vpr::segment

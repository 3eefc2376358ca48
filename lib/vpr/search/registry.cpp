#include <vpr/search/registry.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>
#include <vpr/search/bf/bf.hpp>
#include <vpr/search/bow/bow.hpp>
#include <vpr/search/hbst/hbst.hpp>
#include <vpr/search/lsh/lsh.hpp>
#include <vpr/search/mih/mih.hpp>

namespace vpr::search {

namespace {


std::string known_methods() {
  std::vector<std::string> names;
  for (const Method& m : methods()) names.push_back(m.name);
  return join(names);
}

}  // namespace

const std::vector<Method>& methods() {
  static const std::vector<Method> all{bf::method(), hbst::method(), lsh::method(), bow::method(), mih::method()};
  return all;
}

const Method& method(const std::string& name) {
  for (const Method& m : methods())
    if (m.name == name) return m;
  throw UsageError("unknown search method '" + name + "' (known: " + known_methods() + ")");
}

std::pair<const Method*, nlohmann::json> parse_method_spec(const std::string& text, const std::string& what,
                                                           std::uint64_t seed) {
  const std::string where = what + " '" + text + "'";
  if (seed > kMaxSeed)
    throw UsageError(where + ": seed " + std::to_string(seed) +
                     " is out of range: a seed is 0 to 2^53-1 = " + std::to_string(kMaxSeed));
  const Spec spec = parse_spec(text, where);
  const Method& m = method(spec.name);
  nlohmann::json params = parse_params(spec, m.params, where);
  if (params.contains("seed") && params["seed"] == 0 && seed != 0) params["seed"] = static_cast<std::int64_t>(seed);
  return {&m, std::move(params)};
}

nlohmann::json check_params(const Method& m, const nlohmann::json& stored, const std::string& what) {
  return vpr::check_params(m.params, stored, what);
}

std::unique_ptr<Index> create_index(const std::string& spec, const Header& layout, std::uint64_t seed,
                                    const std::string& what) {
  auto [m, params] = parse_method_spec(spec, what, seed);
  return m->create(params, layout);
}

std::string methods_help() {
  std::string s;
  for (const Method& m : methods()) s += (s.empty() ? "" : " | ") + params_synopsis(m.name, m.params);
  return s;
}

std::string scores_help() {
  std::vector<std::string> each;
  for (const Method& m : methods()) each.push_back(m.name + ": " + join(m.scores));
  return join(each, "; ");
}

std::string methods_details() {
  std::string s = "Search methods (-m NAME[:key=value,...]):\n";
  for (const Method& m : methods()) {
    s += "  " + m.name + ": " + m.summary + " (scores: " + join(m.scores) + ")\n";
    s += params_help(m.params, "      ");
  }
  return s;
}

}  // namespace vpr::search

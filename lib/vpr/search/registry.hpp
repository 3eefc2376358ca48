// Search methods addressed by spec strings (`bf`, `hbst:leaf=50,delta=0.1`): one entry per method
// folder, each with its parameters, their defaults and ranges.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/params.hpp>
#include <vpr/search/index.hpp>

namespace vpr::search {

// A method parameter: the one parameter layer of spec strings (core/params.hpp).
using Param = vpr::Param;

struct Method {
  std::string name;
  std::string summary;  // one line for --help and docs
  std::vector<Param> params;
  // The image scores it offers (QueryOptions::score); the first is the default.
  std::vector<std::string> scores;
  // Creates an empty index; `params` holds every parameter (checked against `params` above).
  std::function<std::unique_ptr<Index>(const nlohmann::json& params, const Header& layout)> create;
};

// Every method, in the order --help lists them.
const std::vector<Method>& methods();
// The method named `name`; throws UsageError listing the known ones.
const Method& method(const std::string& name);

// Parses a spec string (`hbst:leaf=50`) into the method and its complete, checked parameters. A
// parameter `seed` that the spec leaves at 0 takes `seed` (the tools' --seed), so that one option
// seeds every random choice of a run. Throws UsageError naming `what` (the option) for an unknown
// method or parameter, a bad value, or a seed above 2^53-1 (the largest integer that every JSON reader keeps exactly;
// index files and rankings store the parameters as JSON).
std::pair<const Method*, nlohmann::json> parse_method_spec(const std::string& spec, const std::string& what,
                                                           std::uint64_t seed = 0);
// Checks stored parameters (an index file's) and fills defaults; throws FormatError naming `what`.
nlohmann::json check_params(const Method& m, const nlohmann::json& params, const std::string& what);

// An empty index of the method the spec names, for descriptors of `layout`, seeded as
// parse_method_spec says; errors name `what`.
std::unique_ptr<Index> create_index(const std::string& spec, const Header& layout, std::uint64_t seed = 0,
                                    const std::string& what = "--method");

// "bf | hbst:leaf=50,delta=0.1 | ..." for --help: every method with its parameters' defaults.
std::string methods_help();
// Every method, its summary and one line per parameter (params_help), for the --help footer.
std::string methods_details();
// "bf: mutual, nearest; hbst: matches; ..." for --score's help: every method's scores, default first.
std::string scores_help();

}  // namespace vpr::search

// Fuzz target 'json': the one JSON door of every reader (json_fields::parse: the nesting limit, then
// nlohmann's parser). Its verdict must agree with an independent one, nlohmann's SAX parser (which
// does not recurse) counting the depth: valid JSON within the limit is read, valid JSON beyond it
// refused with the nesting message, and what is read prints (compact, indented, indented to a few
// levels) to text that reads back equal.
#include "fuzz_target.hpp"

#include <algorithm>
#include <string>

#include <vpr/core/json_fields.hpp>

namespace {

// Validity and the deepest nesting of arrays and objects, without recursion.
struct DepthSax : nlohmann::json_sax<nlohmann::json> {
  std::size_t depth = 0, deepest = 0;
  bool open() {
    deepest = std::max(deepest, ++depth);
    return true;
  }
  bool close() {
    --depth;
    return true;
  }
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return open(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return close(); }
  bool start_array(std::size_t) override { return open(); }
  bool end_array() override { return close(); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override { return false; }
};

}  // namespace

VPR_FUZZ_TARGET(json) {
  const std::string text = vpr::fuzz::as_text(data);
  DepthSax sax;
  const bool valid = nlohmann::json::sax_parse(text, &sax, nlohmann::json::input_format_t::json, true);
  const bool within = sax.deepest <= vpr::json_fields::kMaxDepth;
  nlohmann::json j;
  try {
    j = vpr::json_fields::parse(text, "fuzz input");
  } catch (const nlohmann::json::exception& e) {
    // A syntax error is the caller's to word (as a door does); the SAX parser must see one too.
    vpr::fuzz::check(!valid, "target json: nlohmann refused JSON its SAX parser accepts");
    throw vpr::FormatError(std::string("fuzz input: invalid JSON: ") + e.what());
  } catch (const vpr::FormatError& e) {
    vpr::fuzz::check(std::string(e.what()).find("nested deeper than") != std::string::npos,
                     std::string("target json: an unexpected error: ") + e.what());
    vpr::fuzz::check(!valid || !within, "target json: valid JSON within the nesting limit was refused");
    throw;
  }
  vpr::fuzz::check(valid && within, "target json: accepted JSON that is invalid or nested beyond the limit");
  for (const int levels : {0, 1, 3, 1000}) {
    const std::string printed = vpr::json_fields::dump_indented(j, levels);
    vpr::fuzz::check(nlohmann::json::parse(printed) == j, "target json: dump_indented does not read back equal");
  }
  vpr::fuzz::check(vpr::json_fields::dump_indented(j, 1000) == j.dump(2), "target json: dump_indented != dump(2)");
}

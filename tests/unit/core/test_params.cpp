#include <catch2/catch.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>

using vpr::parse_spec;

TEST_CASE("spec strings: name, positional argument, key=value items", "[spec]") {
  auto s = parse_spec("kc:9x9,weight=16", "--cue");
  CHECK(s.name == "kc");
  CHECK(s.arg == std::optional<std::string>("9x9"));
  CHECK(s.params == std::map<std::string, std::string>{{"weight", "16"}});

  s = parse_spec("brief:bits=512", "--descriptor");
  CHECK(s.name == "brief");
  CHECK_FALSE(s.arg);
  CHECK(s.params.at("bits") == "512");

  s = parse_spec("hbst:leaf=50,delta=0.1", "--method");
  CHECK_FALSE(s.arg);
  CHECK(s.params.size() == 2);

  s = parse_spec("orb", "--descriptor");
  CHECK(s.name == "orb");
  CHECK_FALSE(s.arg);
  CHECK(s.params.empty());

  s = parse_spec("label:12,map={dir}/labels/{stem}.png,weight=8", "--cue");
  CHECK(s.arg == std::optional<std::string>("12"));
  CHECK(s.params.at("map") == "{dir}/labels/{stem}.png");

  s = parse_spec("depth:8,map=C:/d/{stem}.png", "--cue");  // a colon after the first comma is a value's
  CHECK(s.arg == std::optional<std::string>("8"));
  CHECK(s.params.at("map") == "C:/d/{stem}.png");

  s = parse_spec("kc:", "--cue");
  CHECK(s.arg == std::optional<std::string>(""));
}

TEST_CASE("spec string errors name the option", "[spec]") {
  CHECK_THROWS_AS(parse_spec("", "--cue ''"), vpr::UsageError);
  CHECK_THROWS_WITH(parse_spec(":9x9", "--cue ':9x9'"),
                    Catch::Contains("--cue ':9x9'") && Catch::Contains("empty name"));
  CHECK_THROWS_WITH(parse_spec("kc:9x9,weight", "--cue"), Catch::Contains("'weight' is not key=value"));
  CHECK_THROWS_WITH(parse_spec("kc:9x9,=3", "--cue"), Catch::Contains("'=3' is not key=value"));
  CHECK_THROWS_WITH(parse_spec("kc:9x9,weight=2,weight=3", "--cue"), Catch::Contains("'weight' is given twice"));
  CHECK_THROWS_WITH(parse_spec("hbst:leaf=1,9x9", "--method"), Catch::Contains("'9x9' is not key=value"));
}

TEST_CASE("split keeps empty fields", "[spec]") {
  CHECK(vpr::split("a,,b", ',') == std::vector<std::string>{"a", "", "b"});
  CHECK(vpr::split("", ',') == std::vector<std::string>{""});
  CHECK(vpr::split("9x9", 'x') == std::vector<std::string>{"9", "9"});
}

// ---------------------------------------------------------------------------------------------
// The parameter layer: tables, checked values, uniform messages

namespace {

using vpr::Param;
using T = Param::Type;
using N = Param::Need;

const std::vector<Param>& table() {
  static const std::vector<Param> t{
      {"UxV", T::integer, 0, 1, 100, false, "the interval counts UxV", {}, "", N::required, true, 'x'},
      {"leaf", T::integer, 50, 1, 1e9, false, "leaf size", {}, ""},
      {"delta", T::real, 0.1, 0, 0.5, true, "split balance", {}, ""},
      {"weight", T::integer, 0, 0, 1U << 20, false, "copies", {}, "", N::optional},
      {"mode", T::choice, 0, 0, 0, false, "storage", {"append", "weighted"}, "append"},
      {"map", T::path, 0, 0, 0, false, "a map", {}, "", N::optional},
      {"min", T::real, 0, -vpr::kUnbounded, vpr::kUnbounded, false, "lower end", {}, "", N::required},
      {"scale", T::real, 1, 0, vpr::kUnbounded, true, "factor", {}, ""},
  };
  return t;
}

nlohmann::json parse(const std::string& text) {
  return vpr::parse_params(parse_spec(text, "--x '" + text + "'"), table(), "--x '" + text + "'");
}

}  // namespace

TEST_CASE("params: a spec gives complete, typed values", "[spec][params]") {
  const auto v = parse("kc:9x3,min=-2.5,weight=16,map=a/{stem}.png");
  CHECK(v["UxV"] == nlohmann::json::array({9, 3}));
  CHECK(v["leaf"] == 50);
  CHECK(v["leaf"].is_number_integer());
  CHECK(v["delta"] == 0.1);
  CHECK(v["weight"] == 16);
  CHECK(v["mode"] == "append");
  CHECK(v["map"] == "a/{stem}.png");
  CHECK(v["min"] == -2.5);
  CHECK(v["scale"] == 1.0);
  CHECK(v.size() == 8);
  const auto w = parse("kc:4,min=0,mode=weighted,leaf=1000000000,delta=0.5,scale=1e-3");
  CHECK(w["UxV"] == nlohmann::json::array({4}));
  CHECK_FALSE(w.contains("weight"));  // optional: absent stays absent
  CHECK_FALSE(w.contains("map"));
  CHECK(w["mode"] == "weighted");
  CHECK(w["leaf"] == 1000000000);
  CHECK(w["delta"] == 0.5);
  CHECK(w["scale"] == 0.001);
}

TEST_CASE("params: every error names the spec, the item and why, alike for every type", "[spec][params]") {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"kc:9x9,min=0,leaf=0", "--x 'kc:9x9,min=0,leaf=0': kc: leaf=0: must be in [1, 1000000000]"},
      {"kc:9x9,min=0,weight=-1", "kc: weight=-1: must not be negative"},
      {"kc:9x9,min=0,weight=1048577", "kc: weight=1048577: must be in [0, 1048576]"},
      {"kc:9x9,min=0,leaf=1.5", "kc: leaf=1.5: is not an integer"},
      {"kc:9x9,min=0,leaf=1e3", "kc: leaf=1e3: is not an integer"},
      {"kc:9x9,min=0,leaf=abc", "kc: leaf=abc: is not a number"},
      {"kc:9x9,min=0,leaf=99999999999999999999", "kc: leaf=99999999999999999999: is out of range"},
      {"kc:9x9,min=0,delta=0", "kc: delta=0: must be in (0, 0.5]"},
      {"kc:9x9,min=0,delta=nan", "kc: delta=nan: is not a finite number"},
      {"kc:9x9,min=0,scale=0", "kc: scale=0: must be positive"},
      {"kc:9x9,min=inf", "kc: min=inf: is not a finite number"},
      {"kc:9x9,min=0,mode=fast", "kc: mode=fast: is not one of append, weighted"},
      {"kc:9x0,min=0", "kc: UxV 9x0: '0' must be in [1, 100]"},
      {"kc:9xa,min=0", "kc: UxV 9xa: 'a' is not a number"},
      {"kc:9x9,min=0,size=3",
       "kc: unknown parameter 'size' (its parameters are leaf, delta, weight, mode, map, min, scale)"},
      {"kc:9x9", "kc needs min= (lower end)"},
      {"kc,min=0", "kc needs the interval counts UxV"},
      {"kc:,min=0", "kc needs the interval counts UxV"},
  };
  for (const auto& [spec, message] : cases) {
    INFO("spec '" << spec << "'");
    CHECK_THROWS_AS(parse(spec), vpr::UsageError);
    CHECK_THROWS_WITH(parse(spec), Catch::Contains(message) && Catch::Contains("--x '" + spec + "'"));
  }
  // A table without a positional argument refuses one.
  const std::vector<Param> keyed{{"leaf", T::integer, 50, 1, 1e9, false, "leaf size", {}, ""}};
  CHECK_THROWS_WITH(vpr::parse_params(parse_spec("hbst:9", "--m"), keyed, "--m"),
                    Catch::Contains("--m: hbst: '9' is not key=value; its parameters are leaf"));
  CHECK_THROWS_WITH(vpr::parse_params(parse_spec("bf:x=1", "--m"), {}, "--m"),
                    Catch::Contains("bf: unknown parameter 'x' (it takes no parameters)"));
}

TEST_CASE("params: stored values are re-checked and completed", "[spec][params]") {
  const std::vector<Param> t{{"leaf", T::integer, 50, 1, 1e9, false, "leaf size", {}, ""},
                             {"delta", T::real, 0.1, 0, 0.5, true, "split balance", {}, ""},
                             {"weighting", T::choice, 0, 0, 0, false, "weights", {"tfidf", "tf"}, "tfidf"}};
  const auto v = vpr::check_params(t, nlohmann::json{{"leaf", 7}, {"other", 1}}, "f.vpri");
  CHECK(v == nlohmann::json{{"leaf", 7}, {"delta", 0.1}, {"weighting", "tfidf"}});
  CHECK(vpr::check_params(t, nlohmann::json{{"leaf", 7.0}}, "f")["leaf"].is_number_integer());
  CHECK_THROWS_WITH(vpr::check_params(t, nlohmann::json{{"leaf", 0}}, "f.vpri"),
                    Catch::Contains("f.vpri: parameter leaf must be in [1, 1000000000]"));
  CHECK_THROWS_WITH(vpr::check_params(t, nlohmann::json{{"leaf", 2.5}}, "f"),
                    Catch::Contains("parameter leaf must be an integer"));
  CHECK_THROWS_WITH(vpr::check_params(t, nlohmann::json{{"leaf", "7"}}, "f"), Catch::Contains("is not a number"));
  CHECK_THROWS_WITH(vpr::check_params(t, nlohmann::json{{"weighting", "x"}}, "f"),
                    Catch::Contains("parameter weighting is not one of tfidf, tf"));
  CHECK_THROWS_AS(vpr::check_params(t, nlohmann::json::array(), "f"), vpr::FormatError);
  // A parameter added to the stored format later: a file without it reads with stored_absent, a
  // spec without it with the default.
  std::vector<Param> later = t;
  later[0].stored_absent = 0;
  later[0].min = 0;
  CHECK(vpr::check_params(later, nlohmann::json::object(), "f")["leaf"] == 0);
  CHECK(vpr::check_params(later, nlohmann::json{{"leaf", 7}}, "f")["leaf"] == 7);
  CHECK(vpr::parse_params(parse_spec("hbst", "--m"), later, "--m")["leaf"] == 50);
}

TEST_CASE("params: synopsis and help lines come from the table", "[spec][params]") {
  CHECK(vpr::params_synopsis("kc", table()) == "kc:UxV,leaf=50,delta=0.1,mode=append,min=X,scale=1");
  CHECK(vpr::params_synopsis("bf", {}) == "bf");
  const std::string help = vpr::params_help(table(), "  ");
  CHECK_THAT(help, Catch::Contains("  leaf=50            integer in [1, 1000000000]: leaf size\n"));
  CHECK_THAT(help, Catch::Contains("delta=0.1          number in (0, 0.5]: split balance"));
  CHECK_THAT(help, Catch::Contains("weight=N           integer in [0, 1048576] (optional): copies"));
  CHECK_THAT(help, Catch::Contains("scale=1            number > 0: factor"));
  CHECK_THAT(help, Catch::Contains("min=X              number (required): lower end"));
  CHECK_THAT(help, Catch::Contains("mode=append        one of append, weighted: storage"));
}

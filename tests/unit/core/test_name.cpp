// The one image-name validator, the message escaper and the unique-name check (core/name.hpp).
#include <catch2/catch.hpp>

#include <initializer_list>
#include <string>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>

using namespace vpr;

TEST_CASE("name_problem: UTF-8, non-empty, no TAB/CR/LF/NUL, at most 4 KiB", "[name]") {
  for (const std::string& good :
       std::initializer_list<std::string>{"a.png", "query/0000000.jpg", "caf\xC3\xA9.jpg", "\xE2\x82\xAC",
                                          "\xF0\x9F\x98\x80.png", "with space.png", std::string(kMaxNameBytes, 'x')})
    CHECK(name_problem(good).empty());
  CHECK(name_problem("") == "is empty");
  CHECK(name_problem(std::string("a\0b", 3)) == "contains a NUL byte");
  CHECK(name_problem("a\tb") == "contains a tab");
  CHECK(name_problem("a\rb") == "contains a line break (CR or LF)");
  CHECK(name_problem("a\nb") == "contains a line break (CR or LF)");
  CHECK(name_problem(std::string(kMaxNameBytes + 1, 'x')) == "is longer than 4096 bytes (4097)");
  // Bytes that are not well-formed UTF-8: a stray continuation byte, 0xFF, an overlong '/', a
  // surrogate, past U+10FFFF, a sequence cut at the end.
  for (const std::string& bad : std::initializer_list<std::string>{"a\x80", "a\xFF.png", "\xC0\xAF", "\xED\xA0\x80",
                                                                   "\xF4\x90\x80\x80", "\xE2\x82"})
    CHECK(name_problem(bad) == "is not valid UTF-8");
}

TEST_CASE("check_name and printable: messages name the place and show every byte", "[name]") {
  CHECK_THROWS_AS(check_name("a\xFF", "l.txt: line 3"), FormatError);
  CHECK_THROWS_WITH(check_name("a\xFF", "l.txt: line 3"), "l.txt: line 3: image name 'a\\xFF' is not valid UTF-8");
  CHECK_THROWS_WITH(check_name("", "r.tsv: line 2", "query name"), "r.tsv: line 2: query name '' is empty");
  CHECK_NOTHROW(check_name("ok.png", "x"));
  CHECK(printable(std::string("1\0zz", 4)) == "1\\0zz");
  CHECK(printable("a\tb\r\n\\") == "a\\tb\\r\\n\\\\");
  CHECK(printable("\x01\x7F caf\xC3\xA9") == "\\x01\\x7F caf\xC3\xA9");
  CHECK(printable(std::string(300, 'x')) == std::string(200, 'x') + "... (300 bytes)");
  // A multi-byte character cut by the limit is escaped, never half-shown.
  CHECK(printable("ab\xC3\xA9", 3) == "ab\\xC3... (4 bytes)");
}

TEST_CASE("UniqueNames: the second use of a name names both places", "[name]") {
  UniqueNames names;
  names.add("a", "db.vprs: record 0");
  names.add("b", "db.vprs: record 1");
  CHECK(names.size() == 2);
  CHECK_THROWS_WITH(names.add("a", "db.vprs: record 2"),
                    Catch::StartsWith("db.vprs: record 2: image name 'a' was already used (db.vprs: record 0)"));
  CHECK_THROWS_WITH(names.add("", "db.vprs: record 3"), "db.vprs: record 3: image name '' is empty");
}

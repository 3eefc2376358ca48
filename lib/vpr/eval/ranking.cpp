// Reader of the ranking TSV (formats/ranking.md).
#include <vpr/eval/ranking.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <sstream>
#include <unordered_map>

#include <vpr/core/error.hpp>
#include <vpr/core/params.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::eval {

namespace {

[[noreturn]] void bad_line(const std::string& path, std::size_t line, const std::string& what) {
  throw FormatError(path + ": line " + std::to_string(line) + ": " + what);
}

bool parse_number(const std::string& t, double& v) {
  char* end = nullptr;
  v = std::strtod(t.c_str(), &end);
  return !t.empty() && end == t.c_str() + t.size() && !std::isnan(v);
}

bool parse_count(const std::string& t, std::uint64_t& v) {
  if (t.empty() || t.find_first_not_of("0123456789") != std::string::npos || t.size() > 19) return false;
  v = std::stoull(t);
  return true;
}

}  // namespace

Ranking parse_ranking(const std::string& text, const std::string& name) {
  Ranking rk;
  rk.path = name;
  std::istringstream in(text);
  std::string line;
  bool header = false;
  std::unordered_map<std::string, std::size_t> index;  // query -> position in rk.queries
  std::vector<std::set<std::size_t>> ranks;
  std::size_t last = static_cast<std::size_t>(-1);
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (line[0] == '#') {
      if (line.rfind("#!", 0) == 0) {
        if (header) bad_line(name, n, "'#!' metadata lines come before the column header");
        nlohmann::json j;
        try {
          j = nlohmann::json::parse(line.substr(2));
        } catch (const nlohmann::json::exception& e) {
          bad_line(name, n, std::string("metadata is not valid JSON: ") + e.what());
        }
        if (!j.is_object()) bad_line(name, n, "metadata must be a JSON object");
        rk.meta.update(j);
      } else if (!header) {
        auto cols = split(line.substr(1), '\t');
        for (auto& c : cols) {
          const auto a = c.find_first_not_of(' '), b = c.find_last_not_of(' ');
          c = a == std::string::npos ? "" : c.substr(a, b - a + 1);
        }
        const std::vector<std::string> want = {"query", "rank", "reference", "score", "matches", "seconds"};
        if (cols.size() >= want.size() && std::equal(want.begin(), want.end(), cols.begin())) header = true;
      }
      continue;
    }
    if (!header) bad_line(name, n, "data before the column header '# query<TAB>rank<TAB>reference<TAB>score<TAB>matches<TAB>seconds'");
    const auto cols = split(line, '\t');
    if (cols.size() < 6) bad_line(name, n, "expected 6 tab-separated columns, got " + std::to_string(cols.size()));
    if (cols[0].empty()) bad_line(name, n, "empty query name");
    std::uint64_t rank = 0, matches = 0;
    double score = 0, seconds = 0;
    if (!parse_count(cols[1], rank)) bad_line(name, n, "rank '" + cols[1] + "' is not a non-negative integer");
    if (!parse_number(cols[5], seconds) || seconds < 0) bad_line(name, n, "seconds '" + cols[5] + "' is not a non-negative number");
    const bool empty_result = cols[2] == "-";
    if (!empty_result) {
      if (cols[2].empty()) bad_line(name, n, "empty reference name");
      if (!parse_number(cols[3], score)) bad_line(name, n, "score '" + cols[3] + "' is not a number");
      if (!parse_count(cols[4], matches)) bad_line(name, n, "matches '" + cols[4] + "' is not a non-negative integer");
    }
    auto it = index.find(cols[0]);
    std::size_t qi;
    if (it == index.end()) {
      qi = rk.queries.size();
      index.emplace(cols[0], qi);
      rk.queries.push_back({cols[0], {}, seconds});
      ranks.emplace_back();
    } else {
      qi = it->second;
      if (qi != last) bad_line(name, n, "the lines of query '" + cols[0] + "' are not contiguous");
      rk.queries[qi].seconds = std::max(rk.queries[qi].seconds, seconds);
    }
    last = qi;
    ++rk.lines;
    if (empty_result) continue;
    if (!ranks[qi].insert(rank).second) bad_line(name, n, "rank " + cols[1] + " given twice for query '" + cols[0] + "'");
    rk.queries[qi].items.push_back({rank, cols[2], score, matches});
  }
  if (!header) throw FormatError(name + ": no column header (not a ranking, formats/ranking.md)");
  for (auto& q : rk.queries)
    std::stable_sort(q.items.begin(), q.items.end(), [](const RankedItem& a, const RankedItem& b) { return a.rank < b.rank; });
  return rk;
}

Ranking read_ranking(const std::string& path) {
  if (!io::is_std_stream(path) && std::filesystem::is_directory(path)) throw IoError(path + ": cannot open: is a folder");
  io::ByteSource src(path);  // "-" = stdin, named "stdin" in messages
  return parse_ranking(io::read_complete_lines(src), src.name());
}

namespace {

std::string shortest(double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

}  // namespace

std::string ranking_preamble(const nlohmann::json& meta) {
  return "#! " + meta.dump() + "\n# query\trank\treference\tscore\tmatches\tseconds\n";
}

std::string ranking_lines(const QueryResult& result) {
  // Appended piece by piece: GCC 12 warns falsely (-Wrestrict, bug 105329) on long chains of +.
  const std::string seconds = shortest(result.seconds);
  std::string out;
  const auto line = [&](const std::string& rank, const std::string& reference, const std::string& score,
                        const std::string& matches) {
    for (const std::string* field : {&result.query, &rank, &reference, &score, &matches}) {
      out += *field;
      out += '\t';
    }
    out += seconds;
    out += '\n';
  };
  if (result.items.empty()) line("0", "-", "", "");
  for (const RankedItem& item : result.items)
    line(std::to_string(item.rank), item.reference, shortest(item.score), std::to_string(item.matches));
  return out;
}

}  // namespace vpr::eval

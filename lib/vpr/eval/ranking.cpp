// Reader of the ranking TSV (formats/ranking.md).
#include <vpr/eval/ranking.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::eval {

namespace {

// The columns a ranking header may name (formats/ranking.md sec. 1): the first four are required in
// this order; `matches` and `seconds` are optional and may stand anywhere after them.
struct Columns {
  std::size_t matches = 0, seconds = 0;  // 0 = absent (column 0 is always the query)
  std::size_t needed = 4;                // fields a data line must have
};

// The column header, or nothing if `line` (after its '#') is another comment.
std::optional<Columns> column_header(const std::string& line) {
  auto cols = split(line.substr(1), '\t');
  for (auto& c : cols) {
    const auto a = c.find_first_not_of(' '), b = c.find_last_not_of(' ');
    c = a == std::string::npos ? "" : c.substr(a, b - a + 1);
  }
  const std::vector<std::string> want = {"query", "rank", "reference", "score"};
  if (cols.size() < want.size() || !std::equal(want.begin(), want.end(), cols.begin())) return std::nullopt;
  Columns c;
  for (std::size_t k = want.size(); k < cols.size(); ++k) {
    if (cols[k] == "matches" && c.matches == 0) c.matches = k;
    if (cols[k] == "seconds" && c.seconds == 0) c.seconds = k;
  }
  c.needed = std::max({c.needed, c.matches + 1, c.seconds + 1});
  return c;
}

// A number field of a data line, or the reader's FormatError naming the line, the column and the
// field as it is (escaped: a NUL inside it does not cut the message).
template <class T>
T number_field(const io::LineReader& in, const std::string& text, const char* column, const char* kind) {
  const auto v = parse_number<T>(text);
  if (!v) in.fail(std::string(column) + " '" + printable(text) + "' is not " + kind);
  return *v;
}

}  // namespace

namespace {

// The JSON object of a `#!` (metadata) or `#=` (summary) line.
nlohmann::json object_line(const io::LineReader& in, const std::string& line, const char* what) {
  nlohmann::json j;
  try {
    j = json_fields::parse(std::string_view(line).substr(2), in.where() + ": " + what);
  } catch (const nlohmann::json::exception& e) {
    in.fail(std::string(what) + " is not valid JSON: " + e.what());
  }
  if (!j.is_object()) in.fail(std::string(what) + " must be a JSON object");
  return j;
}

}  // namespace

// The reader's state between queries: the columns, the query being read and the names done.
struct RankingReader::State {
  std::unique_ptr<io::ByteSource> src;
  io::LineReader in;
  std::optional<Columns> header;
  std::unordered_set<std::string> done;                // queries whose lines ended
  std::unordered_map<std::size_t, std::size_t> ranks;  // current query: rank -> line
  std::unordered_map<std::string, std::size_t> refs;   // current query: reference -> line
  std::optional<std::string> pending;                  // a data line read ahead (the next query's first)
  std::size_t pending_number = 0;
  bool ended = false;
  bool summary_seen = false;  // a `#=` line was read: no data line may follow
  explicit State(std::unique_ptr<io::ByteSource> s) : src(std::move(s)), in(*src, io::kMaxLineBytes, true) {}
};

RankingReader::RankingReader(const std::string& path) : RankingReader(open_source(path)) {}

RankingReader::RankingReader(std::unique_ptr<io::ByteSource> source)
    : state_(std::make_unique<State>(std::move(source))) {
  State& st = *state_;
  std::string line;
  // Metadata and comments up to the column header, then the first data line is held back.
  while (!st.header) {
    if (!st.in.next(line)) throw FormatError(st.src->name() + ": no column header (not a ranking, formats/ranking.md)");
    if (line.empty()) continue;
    if (line[0] != '#')
      st.in.fail(
          "data before the column header '# query<TAB>rank<TAB>reference<TAB>score' (then optionally matches, "
          "seconds)");
    if (line.rfind("#=", 0) == 0) st.in.fail("a '#=' summary line comes after the data lines");
    if (line.rfind("#!", 0) == 0) {
      meta_.update(object_line(st.in, line, "metadata"));
    } else {
      st.header = column_header(line);
      if (st.header) timed_ = st.header->seconds != 0;
    }
  }
}

RankingReader::~RankingReader() = default;

const std::string& RankingReader::name() const { return state_->src->name(); }

std::unique_ptr<io::ByteSource> RankingReader::open_source(const std::string& path) {
  if (!io::is_std_stream(path) && std::filesystem::is_directory(path))
    throw IoError(path + ": cannot open: is a folder");
  return std::make_unique<io::ByteSource>(path);  // "-" = stdin, named "stdin" in messages
}

bool RankingReader::next(QueryResult& out) {
  State& st = *state_;
  const io::LineReader& in = st.in;
  bool started = false;
  std::string line;
  for (;;) {
    if (st.pending) {
      line = std::move(*st.pending);
      st.pending.reset();
    } else if (st.ended || !st.in.next(line)) {
      st.ended = true;
      break;
    }
    const std::size_t n = in.line_number();
    if (line.empty()) continue;
    if (line[0] == '#') {
      if (line.rfind("#!", 0) == 0) in.fail("'#!' metadata lines come before the column header");
      if (line.rfind("#=", 0) == 0) {
        summary_.update(object_line(st.in, line, "summary"));
        st.summary_seen = true;
      }
      continue;
    }
    if (st.summary_seen) in.fail("a data line after a '#=' summary line (summary lines come after the last data line)");
    const auto cols = split(line, '\t');
    if (cols.size() < st.header->needed)
      in.fail("expected " + std::to_string(st.header->needed) + " tab-separated columns, got " +
              std::to_string(cols.size()));
    check_name(cols[0], in.where(), "query name");
    if (started && cols[0] != out.query) {
      st.pending = std::move(line);  // the next query's first line: read again by the next call
      break;
    }
    const auto rank = number_field<std::size_t>(in, cols[1], "rank", "a non-negative integer");
    double seconds = 0;
    if (st.header->seconds != 0) {
      seconds = number_field<double>(in, cols[st.header->seconds], "seconds", "a non-negative number");
      if (seconds < 0) in.fail("seconds '" + cols[st.header->seconds] + "' is not a non-negative number");
    }
    const bool empty_result = cols[2] == "-";
    double score = 0;
    std::uint64_t matches = 0;
    if (!empty_result) {
      check_name(cols[2], in.where(), "reference name");
      score = number_field<double>(in, cols[3], "score", "a finite number");
      if (st.header->matches != 0)
        matches = number_field<std::uint64_t>(in, cols[st.header->matches], "matches", "a non-negative integer");
    }
    if (!started) {
      if (st.done.count(cols[0]) != 0) in.fail("the lines of query '" + printable(cols[0]) + "' are not contiguous");
      started = true;
      out = QueryResult{cols[0], {}, seconds};
      st.ranks.clear();
      st.refs.clear();
    } else {
      out.seconds = std::max(out.seconds, seconds);
    }
    ++lines_;
    if (empty_result) continue;
    if (const auto [r, fresh] = st.ranks.emplace(rank, n); !fresh)
      in.fail("rank " + cols[1] + " given twice for query '" + printable(cols[0]) + "' (first at line " +
              std::to_string(r->second) + ")");
    // A reference ranked twice for one query would count its relevance twice: every metric could
    // pass 1 (formats/ranking.md sec. 2).
    if (const auto [r, fresh] = st.refs.emplace(cols[2], n); !fresh)
      in.fail("reference '" + printable(cols[2]) + "' already ranked at line " + std::to_string(r->second));
    out.items.push_back({rank, cols[2], score, matches});
  }
  if (!started) return false;
  st.done.insert(out.query);
  std::stable_sort(out.items.begin(), out.items.end(),
                   [](const RankedItem& a, const RankedItem& b) { return a.rank < b.rank; });
  return true;
}

namespace {

Ranking read_lines(std::unique_ptr<io::ByteSource> src) {
  RankingReader reader(std::move(src));
  Ranking rk;
  rk.path = reader.name();
  rk.meta = reader.meta();
  rk.timed = reader.timed();
  for (QueryResult q; reader.next(q);) rk.queries.push_back(std::move(q));
  rk.meta.update(reader.summary());
  rk.lines = reader.lines();
  return rk;
}

}  // namespace

Ranking parse_ranking(const std::string& text, const std::string& name) {
  return read_lines(std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, text, name));
}

Ranking read_ranking(const std::string& path) { return read_lines(RankingReader::open_source(path)); }

namespace {

std::string shortest(double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

}  // namespace

namespace {

// "<tag> <json>": a `#!` or `#=` line within the line limit.
std::string json_line(const char* tag, const nlohmann::json& j, const char* what) {
  if (!j.is_object()) throw FormatError(std::string("ranking: ") + what + " must be a JSON object");
  std::string line = std::string(tag) + " " + j.dump();
  if (line.size() > io::kMaxLineBytes)
    throw FormatError(std::string("ranking: the ") + what + " line is " + std::to_string(line.size()) +
                      " bytes; a line holds at most " + std::to_string(io::kMaxLineBytes));
  return line + "\n";
}

}  // namespace

// The writer refuses what the reader above refuses (FormatError naming the query and the field).
std::string ranking_preamble(const nlohmann::json& meta) {
  return json_line("#!", meta, "metadata") + "# query\trank\treference\tscore\tmatches\tseconds\n";
}

std::string ranking_summary(const nlohmann::json& summary) { return json_line("#=", summary, "summary"); }

std::string ranking_lines(const QueryResult& result) {
  check_name(result.query, "ranking", "query name");
  const std::string where = "ranking: query '" + printable(result.query) + "'";
  // A line starting with '#' is a comment (formats/ranking.md sec. 1): the query would vanish.
  if (result.query.front() == '#') throw FormatError(where + ": a query name starting with '#' reads as a comment");
  if (!std::isfinite(result.seconds) || result.seconds < 0)
    throw FormatError(where + ": seconds " + shortest(result.seconds) + " is not a non-negative number");
  std::unordered_set<std::size_t> ranks;
  std::unordered_set<std::string_view> references;
  for (const RankedItem& item : result.items) {
    check_name(item.reference, where, "reference name");
    if (item.reference == "-") throw FormatError(where + ": reference '-' means no result (formats/ranking.md sec. 3)");
    if (!std::isfinite(item.score))
      throw FormatError(where + ": reference '" + printable(item.reference) + "': score " + shortest(item.score) +
                        " is not a finite number");
    if (!ranks.insert(item.rank).second)
      throw FormatError(where + ": rank " + std::to_string(item.rank) + " given twice");
    if (!references.insert(item.reference).second)
      throw FormatError(where + ": reference '" + printable(item.reference) + "' ranked twice");
  }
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

// Ground-truth model and readers (formats/ground-truth.md).
#include <vpr/eval/ground_truth.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <set>
#include <sstream>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/number.hpp>
#include <vpr/core/params.hpp>
#include <vpr/io/byte_io.hpp>

namespace vpr::eval {

namespace {

int strength(Relevance r) { return r == Relevance::kGood ? 2 : r == Relevance::kOk ? 1 : 0; }

// Calls fn(line, reader) for every line of `path` ("-" = stdin, named "stdin" in messages), read by
// the one bounded line reader (formats/ground-truth.md: lines of at most 1 MiB). With `complete`,
// the last line must end with a line end (the TSV that vpr-groundtruth writes; the datasets'
// native files are taken as they come).
void for_each_line(const std::string& path, bool complete,
                   const std::function<void(std::string&, const io::LineReader&)>& fn) {
  if (!io::is_std_stream(path) && std::filesystem::is_directory(path))
    throw IoError(path + ": is a folder, expected a file");
  io::ByteSource src(path);
  io::LineReader in(src, io::kMaxLineBytes, complete);
  std::string line;
  while (in.next(line)) fn(line, in);
}

// The name of an input in messages: "stdin" for "-".
std::string shown(const std::string& path) { return io::display_name(path, false); }

[[noreturn]] void bad_line(const std::string& path, std::size_t line, const std::string& what) {
  throw FormatError(path + ": line " + std::to_string(line) + ": " + what);
}

std::vector<std::string> tokens(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream s(line);
  std::string t;
  while (s >> t) out.push_back(t);
  return out;
}

// Whether the line (its line end already stripped by the line reader) is blank or a comment.
bool skip_line(const std::string& line) {
  const auto first = line.find_first_not_of(" \t");
  return first == std::string::npos || line[first] == '#';
}

// Calls fn(fields, line number) for every line of `path` ("-" = stdin) that is neither blank nor a
// comment, the fields split at white space. IoError for a file that cannot be read.
void for_each_record(const std::string& path,
                     const std::function<void(const std::vector<std::string>&, std::size_t)>& fn) {
  for_each_line(path, false, [&](std::string& line, const io::LineReader& in) {
    if (!skip_line(line)) fn(tokens(line), in.line_number());
  });
}

// An image name of a native ground truth as the descriptor sets spell it, checked by the one name
// validator (core/name.hpp) at line `n` of `path`.
std::string styled(const NameStyle& s, const std::string& name, const std::string& path, std::size_t n) {
  std::string out = s.prefix + name + s.suffix;
  check_name(out, path + ": line " + std::to_string(n));
  return out;
}

// A finite number, or the FormatError naming the line (the text escaped).
void number_token(const std::string& t, const std::string& path, std::size_t n, const char* what = "a number") {
  if (!parse_number<double>(t)) bad_line(path, n, "'" + printable(t) + "' is not " + what);
}

}  // namespace

const char* relevance_name(Relevance r) {
  switch (r) {
    case Relevance::kGood:
      return "good";
    case Relevance::kOk:
      return "ok";
    case Relevance::kJunk:
      return "junk";
  }
  return "good";
}

void GroundTruth::add_query(const std::string& query) {
  if (labels_.emplace(query, std::map<std::string, Relevance>{}).second) queries_.push_back(query);
}

void GroundTruth::add(const std::string& query, const std::string& reference, Relevance r) {
  add_query(query);
  auto& m = labels_[query];
  auto [it, fresh] = m.emplace(reference, r);
  if (fresh) {
    ++referenced_[reference];
  } else if (strength(r) > strength(it->second)) {
    it->second = r;
  }
}

const std::map<std::string, Relevance>& GroundTruth::labels(const std::string& q) const {
  static const std::map<std::string, Relevance> none;
  auto it = labels_.find(q);
  return it == labels_.end() ? none : it->second;
}

const Relevance* GroundTruth::label(const std::string& q, const std::string& r) const {
  auto it = labels_.find(q);
  if (it == labels_.end()) return nullptr;
  auto jt = it->second.find(r);
  return jt == it->second.end() ? nullptr : &jt->second;
}

std::size_t GroundTruth::positives(const std::string& q) const {
  std::size_t n = 0;
  for (const auto& [r, rel] : labels(q))
    if (rel != Relevance::kJunk) ++n;
  return n;
}

std::size_t GroundTruth::total_positives() const {
  std::size_t n = 0;
  for (const auto& q : queries_) n += positives(q);
  return n;
}

std::size_t GroundTruth::pairs() const {
  std::size_t n = 0;
  for (const auto& [q, m] : labels_) n += m.size();
  return n;
}

bool GroundTruth::names(const std::string& image) const {
  return labels_.count(image) != 0 || referenced_.count(image) != 0;
}

std::vector<std::string> GroundTruth::images() const {
  std::set<std::string> all;
  for (const auto& [q, m] : labels_) all.insert(q);
  for (const auto& [r, n] : referenced_) all.insert(r);
  return {all.begin(), all.end()};
}

// formats/ground-truth.md sec. 2.
GroundTruth read_ground_truth_tsv(const std::string& path_arg) {
  const std::string path = shown(path_arg);
  GroundTruth gt;
  for_each_line(path_arg, true, [&](std::string& line, const io::LineReader& in) {
    if (skip_line(line)) return;
    const std::size_t n = in.line_number();
    const auto cols = split(line, '\t');
    if (cols.size() > 3)
      bad_line(path, n,
               "expected query<TAB>reference[<TAB>good|ok|junk], got " + std::to_string(cols.size()) + " columns");
    // Names as every format has them (formats/descriptor-set.md sec. 2): a name with a CR would
    // not even survive being written again.
    check_name(cols[0], in.where(), "query name");
    if (cols.size() == 1) {
      gt.add_query(cols[0]);
      return;
    }
    check_name(cols[1], in.where(), "reference name");
    Relevance r = Relevance::kGood;
    if (cols.size() == 3) {
      if (cols[2] == "good")
        r = Relevance::kGood;
      else if (cols[2] == "ok")
        r = Relevance::kOk;
      else if (cols[2] == "junk")
        r = Relevance::kJunk;
      else
        bad_line(path, n, "label '" + printable(cols[2]) + "' is not good, ok or junk");
    }
    gt.add(cols[0], cols[1], r);
  });
  return gt;
}

std::string ground_truth_tsv(const GroundTruth& gt) {
  std::string out = "# query\treference\tlabel\n";
  for (const auto& q : gt.queries()) {
    const auto& m = gt.labels(q);
    if (m.empty()) out += q + "\n";
    for (const auto& [r, rel] : m) out += q + "\t" + r + "\t" + relevance_name(rel) + "\n";
  }
  return out;
}

std::string name_lines(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += n + "\n";
  return out;
}

GroundTruth read_pairs(const std::string& path_arg, const NameStyle& style) {
  const std::string path = shown(path_arg);
  GroundTruth gt;
  for_each_record(path_arg, [&](const std::vector<std::string>& t, std::size_t n) {
    const std::string q = styled(style, t[0], path, n);
    if (gt.has_query(q)) bad_line(path, n, "query '" + printable(t[0]) + "' listed twice");
    gt.add_query(q);
    for (std::size_t i = 1; i < t.size(); ++i) gt.add(q, styled(style, t[i], path, n), Relevance::kGood);
  });
  return gt;
}

std::vector<std::string> read_index_names(const std::string& path) {
  namespace fs = std::filesystem;
  std::vector<std::string> names;
  if (!io::is_std_stream(path) && fs::is_directory(path)) {
    std::vector<std::string> files;
    for (const auto& e : fs::directory_iterator(path)) {
      const std::string file = e.path().filename().string();
      if (!file.empty() && file[0] != '.' && e.is_regular_file()) files.push_back(file);
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) names.push_back((fs::path(path) / f).string());
    return names;
  }
  // As vpr-extract reads an image list: '#' starts a comment, surrounding blanks are trimmed,
  // blank lines are skipped, the name is kept as written.
  for_each_line(path, false, [&](std::string& line, const io::LineReader& in) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos) return;
    const auto last = line.find_last_not_of(" \t\r");
    std::string image = line.substr(first, last - first + 1);
    check_name(image, in.where());
    names.push_back(std::move(image));
  });
  return names;
}

GroundTruth read_index_pairs(const std::string& path_arg, const IndexNames& lists, IndexStats* stats) {
  const std::string path = shown(path_arg);
  IndexStats counts;
  GroundTruth gt;
  std::set<std::size_t> seen;
  // The name of index token `t` in `names`; nullptr if it is out of range and dropping is allowed.
  auto lookup = [&](const std::string& t, const std::vector<std::string>& names, const std::string& list,
                    const char* what, std::size_t n) -> const std::string* {
    const auto index = parse_number<std::size_t>(t);
    if (!index) bad_line(path, n, std::string(what) + " index '" + printable(t) + "' is not a non-negative integer");
    const std::size_t k = *index;
    if (k < names.size()) return &names[k];
    if (lists.drop_out_of_range) return nullptr;
    bad_line(path, n,
             std::string(what) + " index " + t + " is outside " + list + " (" + std::to_string(names.size()) +
                 " names" + (names.empty() ? std::string() : ", 0.." + std::to_string(names.size() - 1)) + ")");
  };
  for_each_record(path_arg, [&](const std::vector<std::string>& t, std::size_t n) {
    const std::string* q = lookup(t[0], lists.queries, shown(lists.query_list), "query", n);
    if (q == nullptr) {
      ++counts.dropped_queries;
      return;
    }
    if (!seen.insert(static_cast<std::size_t>(q - lists.queries.data())).second)
      bad_line(path, n, "query index " + t[0] + " listed twice");
    if (gt.has_query(*q)) bad_line(path, n, "query '" + *q + "' (index " + t[0] + ") listed twice");
    gt.add_query(*q);
    for (std::size_t i = 1; i < t.size(); ++i) {
      const std::string* r = lookup(t[i], lists.references, shown(lists.reference_list), "reference", n);
      if (r == nullptr)
        ++counts.dropped_references;
      else
        gt.add(*q, *r, Relevance::kGood);
    }
  });
  if (stats != nullptr) *stats = counts;
  return gt;
}

GroundTruth read_groups(const std::string& path_arg, const NameStyle& style) {
  const std::string path = shown(path_arg);
  std::vector<std::pair<std::string, std::string>> items;  // image, group
  std::set<std::string> seen;
  for_each_record(path_arg, [&](const std::vector<std::string>& t, std::size_t n) {
    if (t.size() != 2) bad_line(path, n, "expected 'image group', got " + std::to_string(t.size()) + " fields");
    if (!seen.insert(t[0]).second) bad_line(path, n, "image '" + printable(t[0]) + "' listed twice");
    items.emplace_back(styled(style, t[0], path, n), t[1]);
  });
  std::map<std::string, std::vector<std::string>> groups;
  for (const auto& [img, g] : items) groups[g].push_back(img);
  GroundTruth gt;
  for (const auto& [img, g] : items) {
    gt.add_query(img);
    for (const auto& other : groups[g])
      if (other != img) gt.add(img, other, Relevance::kGood);
  }
  return gt;
}

GroundTruth read_oxford(const std::string& folder, bool paris, const NameStyle& style) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(folder)) throw IoError(folder + ": no such folder");
  std::vector<std::string> stems;
  for (const auto& e : fs::directory_iterator(folder)) {
    const std::string name = e.path().filename().string();
    const std::string tail = "_query.txt";
    if (name.size() > tail.size() && name.compare(name.size() - tail.size(), tail.size(), tail) == 0)
      stems.push_back(name.substr(0, name.size() - tail.size()));
  }
  std::sort(stems.begin(), stems.end());
  if (stems.empty()) throw FormatError(folder + ": no *_query.txt files (not an Oxford/Paris gt_files folder)");
  auto image = [&](const std::string& base, const std::string& file, std::size_t n) {
    if (!paris) return styled(style, base, file, n);
    // paris_<landmark>_NNNNNN: the landmark is between the first and the last '_'.
    const auto a = base.find('_'), b = base.rfind('_');
    if (a == std::string::npos || b == a)
      bad_line(file, n, "'" + printable(base) + "' is not a Paris image name (paris_<landmark>_<number>)");
    return styled(style, base.substr(a + 1, b - a - 1) + "/" + base, file, n);
  };
  GroundTruth gt;
  for (const auto& stem : stems) {
    const std::string qfile = (fs::path(folder) / (stem + "_query.txt")).string();
    std::string query;
    for_each_record(qfile, [&](const std::vector<std::string>& t, std::size_t n) {
      if (!query.empty()) bad_line(qfile, n, "a query file names one query");
      if (t.size() != 5)
        bad_line(qfile, n, "expected 'image x1 y1 x2 y2', got " + std::to_string(t.size()) + " fields");
      for (std::size_t i = 1; i < 5; ++i) number_token(t[i], qfile, n);
      std::string base = t[0];
      if (base.rfind("oxc1_", 0) == 0) base = base.substr(5);
      query = image(base, qfile, n);
    });
    if (query.empty()) throw FormatError(qfile + ": names no query");
    gt.add_query(query);
    const std::pair<const char*, Relevance> kinds[] = {
        {"_good.txt", Relevance::kGood}, {"_ok.txt", Relevance::kOk}, {"_junk.txt", Relevance::kJunk}};
    for (const auto& [suffix, rel] : kinds) {
      const std::string file = (fs::path(folder) / (stem + suffix)).string();
      if (!fs::exists(file)) throw IoError(file + ": cannot open (every query needs _good, _ok and _junk lists)");
      // rel by value: a structured binding cannot be captured by clang 14 (the fuzz build's compiler).
      for_each_record(file, [&, relevance = rel](const std::vector<std::string>& t, std::size_t n) {
        if (t.size() != 1) bad_line(file, n, "expected one image name, got " + std::to_string(t.size()) + " fields");
        gt.add(query, image(t[0], file, n), relevance);
      });
    }
  }
  return gt;
}

GroundTruth read_holidays(const std::string& path_arg, const NameStyle& style) {
  const std::string path = shown(path_arg);
  GroundTruth gt;
  for_each_record(path_arg, [&](const std::vector<std::string>& t, std::size_t n) {
    if (t.size() % 2 != 1) bad_line(path, n, "expected 'query 0 ref1 1 ref2 ...' (query, then rank and image pairs)");
    const std::string q = styled(style, t[0], path, n);
    if (gt.has_query(q)) bad_line(path, n, "query '" + printable(t[0]) + "' listed twice");
    gt.add_query(q);
    for (std::size_t i = 1; i + 1 < t.size(); i += 2) {
      number_token(t[i], path, n, "a rank number");
      if (t[i + 1] != t[0]) gt.add(q, styled(style, t[i + 1], path, n), Relevance::kGood);
    }
  });
  return gt;
}

GroundTruth read_zubud(const std::string& path_arg, int views, const NameStyle& style) {
  const std::string path = shown(path_arg);
  if (views < 1) throw UsageError("zubud: --views must be at least 1");
  GroundTruth gt;
  for_each_record(path_arg, [&](const std::vector<std::string>& t, std::size_t n) {
    if (t.size() == 2 && (t[0] == "Query" || t[0] == "query")) return;  // a header line
    if (t.size() != 2) bad_line(path, n, "expected 'query object', got " + std::to_string(t.size()) + " fields");
    std::string object = t[1];
    const auto dot = object.find('.');
    if (dot != std::string::npos) object = object.substr(0, dot);
    if (object.rfind("object", 0) != 0)
      bad_line(path, n, "'" + printable(t[1]) + "' is not a ZuBuD object (object####)");
    const std::string q = styled(style, t[0], path, n);
    for (int v = 1; v <= views; ++v) {
      char buf[32];
      std::snprintf(buf, sizeof buf, ".view%02d.png", v);
      gt.add(q, styled(style, object + buf, path, n), Relevance::kGood);
    }
  });
  return gt;
}

std::string frame_name(const std::string& pattern, std::size_t i) {
  const auto pct = pattern.find('%');
  if (pct == std::string::npos || pattern.find('%', pct + 1) != std::string::npos)
    throw UsageError("frame pattern '" + pattern + "' needs exactly one %d (e.g. %06d.png)");
  std::size_t k = pct + 1;
  const bool zero = k < pattern.size() && pattern[k] == '0';
  std::size_t width = 0;
  while (k < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[k])))
    width = width * 10 + static_cast<std::size_t>(pattern[k++] - '0');
  if (k >= pattern.size() || pattern[k] != 'd' || width > 32)
    throw UsageError("frame pattern '" + pattern + "' needs exactly one %d (e.g. %06d.png)");
  std::string digits = std::to_string(i);
  if (digits.size() < width) digits.insert(0, width - digits.size(), zero ? '0' : ' ');
  return pattern.substr(0, pct) + digits + pattern.substr(k + 1);
}

GroundTruth read_kitti_poses(const std::string& path_arg, const KittiOptions& o) {
  if (o.every == 0) throw UsageError("kitti-poses: --every must be at least 1");
  frame_name(o.frame_pattern, 0);  // validates the pattern
  const std::string path = shown(path_arg);
  std::vector<std::array<double, 12>> poses;
  for_each_line(path_arg, false, [&](std::string& line, const io::LineReader& in) {
    const std::size_t n = in.line_number();
    if (skip_line(line)) bad_line(path, n, "blank line (a poses file has one pose per frame)");
    const auto t = tokens(line);
    if (t.size() != 12) bad_line(path, n, "expected 12 numbers (a 3x4 pose), got " + std::to_string(t.size()));
    std::array<double, 12> p{};
    for (std::size_t i = 0; i < 12; ++i) {
      const auto v = parse_number<double>(t[i]);
      if (!v) bad_line(path, n, "'" + printable(t[i]) + "' is not a number");
      p[i] = *v;
    }
    poses.push_back(p);
  });
  GroundTruth gt;
  for (std::size_t q = 0; q < poses.size(); q += o.every) {
    const std::string qname = frame_name(o.frame_pattern, q);
    gt.add_query(qname);
    const auto& a = poses[q];
    for (std::size_t r = 0; r + o.min_gap <= q; r += o.every) {
      const auto& b = poses[r];
      const double dx = a[3] - b[3], dy = a[7] - b[7], dz = a[11] - b[11];
      if (std::sqrt(dx * dx + dy * dy + dz * dz) > o.max_distance) continue;
      // Relative rotation angle: acos((trace(Ra^T Rb) - 1) / 2).
      double trace = 0;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          trace += a[static_cast<std::size_t>(4 * i + j)] * b[static_cast<std::size_t>(4 * i + j)];
      const double c = std::clamp((trace - 1.0) / 2.0, -1.0, 1.0);
      if (std::acos(c) > o.max_angle) continue;
      gt.add(qname, frame_name(o.frame_pattern, r), Relevance::kGood);
    }
  }
  return gt;
}

GroundTruth read_native(const std::string& form, const std::string& path, const NativeOptions& o, IndexStats* stats) {
  if (form == "tsv") return read_ground_truth_tsv(path);
  NameStyle style = o.style;
  const bool oxford = form == "oxford" || form == "paris";
  if (oxford && !o.suffix_given) style.suffix = ".jpg";
  if (oxford) return read_oxford(path, form == "paris", style);
  if (form == "holidays") return read_holidays(path, style);
  if (form == "zubud") return read_zubud(path, o.views, style);
  if (form == "groups") return read_groups(path, style);
  if (form == "pairs") return o.lists != nullptr ? read_index_pairs(path, *o.lists, stats) : read_pairs(path, style);
  if (form == "kitti-poses") {
    KittiOptions kitti = o.kitti;
    kitti.frame_pattern = style.prefix + kitti.frame_pattern + style.suffix;
    return read_kitti_poses(path, kitti);
  }
  std::string known = "tsv";
  for (const char* f : kNativeForms) known += ", " + std::string(f);
  throw UsageError("ground truth form '" + form + "' is not one of " + known);
}

}  // namespace vpr::eval

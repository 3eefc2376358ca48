// Fuzz target 'ranking': the ranking TSV (formats/ranking.md). A ranking the reader accepts, written
// again as vpr-query writes it, must read back to the same queries, items and metadata.
#include "fuzz_target.hpp"

#include <vpr/eval/ranking.hpp>

namespace {

bool same(const vpr::eval::Ranking& a, const vpr::eval::Ranking& b) {
  if (a.meta != b.meta || a.queries.size() != b.queries.size()) return false;
  for (std::size_t q = 0; q < a.queries.size(); ++q) {
    const auto &x = a.queries[q], &y = b.queries[q];
    if (x.query != y.query || x.seconds != y.seconds || x.items.size() != y.items.size()) return false;
    for (std::size_t i = 0; i < x.items.size(); ++i) {
      const auto &u = x.items[i], &v = y.items[i];
      if (u.rank != v.rank || u.reference != v.reference || u.score != v.score || u.matches != v.matches) return false;
    }
  }
  return true;
}

void read_only(vpr::fuzz::Bytes data) { vpr::eval::parse_ranking(vpr::fuzz::as_text(data), "fuzz input"); }

}  // namespace

VPR_FUZZ_TARGET(ranking) {
  vpr::fuzz::check_refuses_long_line(data, &read_only, "ranking");
  const vpr::eval::Ranking rk = vpr::eval::parse_ranking(vpr::fuzz::as_text(data), "fuzz input");
  std::string text = vpr::eval::ranking_preamble(rk.meta);
  for (const auto& q : rk.queries) text += vpr::eval::ranking_lines(q);
  vpr::eval::Ranking back;
  try {
    back = vpr::eval::parse_ranking(text, "round trip");
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target ranking: a ranking the reader accepted does not read back: ") + e.what());
  }
  vpr::fuzz::check(same(rk, back), "target ranking: the round trip changed the ranking");
}

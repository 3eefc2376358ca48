// Bag of binary words (bow.hpp; payload formats/index.md sec. 4.4).
//
// The index keeps every added descriptor (packed rows, image order), and, once it has a vocabulary,
// every image's bag-of-words vector in an inverted index (word -> (image, weight)) and its direct
// index (the node at depth `direct` of every descriptor, sorted by node). Scores:
//   vocabulary:   the chosen scoring over the inverted index (vocabulary.hpp score()); matches = shared words;
//   associations: for every image sharing a word with the query, query descriptor i and the image's
//                 descriptors in i's direct-index node: accepted when the best distance is <= the
//                 threshold and < 0.6 x the second best (no second: accepted); score = accepted /
//                 the image's descriptor count; matches = accepted.
// Vocabulary source: vocabulary=FILE (loaded at the first add or train, never retrained), or trained
// on the database descriptors in train(): the first train() with descriptors builds it, and a later
// train() rebuilds it (re-transforming every image) once the index holds at least `retrain` (2)
// times the descriptors the current vocabulary was trained on. vpr-index's single train() therefore
// trains once on everything; the incremental protocol retrains at 2, 4, 8 ... times the first frame's
// count (amortised cost about twice one training on the final database). Its early vocabularies,
// trained on a few frames, have coarse words; their vocabulary scores are scaled down (min_train,
// vocabulary_trust()).
#include <vpr/search/bow/bow.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/payload.hpp>

namespace vpr::search::bow {

namespace {

constexpr std::uint8_t kStateNone = 0;
constexpr std::uint8_t kStateDatabase = 1;
constexpr std::uint8_t kStateFile = 2;
constexpr double kRatio = 0.6;

struct Posting {
  std::uint32_t image;
  double weight;
};

struct Settings {
  std::uint32_t k = 10, levels = 6;
  Weighting weighting = Weighting::tfidf;
  Scoring scoring = Scoring::l1;
  std::int64_t direct = -1;
  std::string vocabulary;
  std::uint64_t seed = 0;
  std::int64_t min_train = -1;  // -1: auto, k^(levels-1)
  double retrain = 2;
};

struct Scratch {
  std::vector<double> acc;
  std::vector<std::uint32_t> shared;
  std::vector<std::uint32_t> touched;
};

class BowIndex final : public Index {
 public:
  BowIndex(const Header& layout, Settings s) : Index("bow", layout), s_(std::move(s)), R_(metric().row_words()) {
    offsets_.push_back(0);
  }

  nlohmann::json params() const override {
    return {{"k", static_cast<std::int64_t>(voc_ ? voc_->k() : s_.k)},
            {"levels", static_cast<std::int64_t>(voc_ ? voc_->levels() : s_.levels)},
            {"weighting", name(s_.weighting)},
            {"scoring", name(s_.scoring)},
            {"direct", s_.direct},
            {"vocabulary", s_.vocabulary},
            {"seed", static_cast<std::int64_t>(s_.seed)},
            {"min_train", s_.min_train < 0 ? nlohmann::json("auto") : nlohmann::json(s_.min_train)},
            {"retrain", s_.retrain}};
  }

  // Trains (or loads) the vocabulary on context.threads workers, reporting descriptors clustered
  // to context.progress, and re-transforms every image with it.
  void train(const TrainContext& context) override {
    const unsigned threads = std::max(1U, context.threads);
    if (!s_.vocabulary.empty()) {
      load_file(threads);
      return;
    }
    if (descriptors() == 0) return;
    if (voc_ && static_cast<double>(descriptors()) < s_.retrain * static_cast<double>(trained_on_)) return;
    TrainOptions o;
    o.k = s_.k;
    o.levels = s_.levels;
    o.weighting = s_.weighting;
    o.scoring = s_.scoring;
    o.seed = s_.seed;
    o.threads = threads;
    o.progress = context.progress;
    voc_ = std::make_shared<Vocabulary>(
        Vocabulary::train(metric(), layout().layout_string(), rows_.data(), rows_.size() / R_, offsets_, o));
    trained_on_ = descriptors();
    state_ = kStateDatabase;
    reindex(threads);
  }

  std::vector<Hit> query(const ImageRecord& q, const QueryOptions& options) const override;
  std::uint64_t memory_bytes() const override;
  nlohmann::json stats() const override;
  void save_payload(PayloadWriter& out) const override;
  void load_payload(PayloadReader& in) override;

 protected:
  void add_rows(std::uint32_t image, const BitMatrix& rows) override {
    if (rows.rows() > 0 && rows.stride_words() != R_) throw UsageError("bow: rows do not have the layout's row width");
    if (!s_.vocabulary.empty()) load_file(1);
    Entry e;
    if (voc_) e = transform(rows.data(), rows.rows());
    const std::size_t before = rows_.size();
    try {
      rows_.insert(rows_.end(), rows.data(), rows.data() + rows.rows() * R_);
      offsets_.push_back(offsets_.back() + rows.rows());
      if (voc_) append(image, e);
    } catch (...) {
      rows_.resize(before);
      if (offsets_.size() > image + 1) offsets_.resize(image + 1);
      throw;
    }
  }

 private:
  struct Entry {
    BowVector v;
    std::vector<std::pair<std::uint32_t, std::uint32_t>> direct;  // (node, feature) sorted
  };

  // A vocabulary trained on fewer than min_train descriptors (the ones of the incremental protocol's
  // first frames) has coarse words in which unrelated images share much; its vocabulary scores are
  // scaled by trained_on / min_train, so that they rank below the scores of vocabularies trained on
  // enough descriptors in one PR curve (docs/performance.md, bow). A ranking is unchanged by it. The
  // count is the vocabulary's own (formats/vocabulary.md sec. 2), so a vocabulary trained in place and
  // the same one saved by vpr-index --train-vocabulary and loaded from its file score alike; a
  // vocabulary that records no count (ORB-SLAM's text format) is not scaled.
  double vocabulary_trust() const {
    if (!voc_) return 1.0;
    const std::uint64_t m = min_train();
    // In place, the payload's count (index files whose embedded vocabulary predates its own count).
    const std::uint64_t n = state_ == kStateDatabase ? trained_on_ : voc_->trained_on();
    if (n == 0 || n >= m) return 1.0;
    return static_cast<double>(n) / static_cast<double>(m);
  }
  // auto: k^(levels-1) of the vocabulary in use (a file's own k and levels, which may differ from the
  // parameters').
  std::uint64_t min_train() const {
    if (s_.min_train >= 0) return static_cast<std::uint64_t>(s_.min_train);
    const std::uint32_t k = voc_ ? voc_->k() : s_.k, levels = voc_ ? voc_->levels() : s_.levels;
    std::uint64_t n = 1;
    for (std::uint32_t l = 1; l < levels; ++l) n *= k;  // at most 64^9 < 2^63
    return n;
  }

  std::uint32_t direct_level() const {
    const std::uint32_t L = voc_ ? voc_->levels() : s_.levels;
    if (s_.direct < 0) return L >= 2 ? L - 2 : 0;
    return std::min<std::uint32_t>(static_cast<std::uint32_t>(s_.direct), L);
  }

  void load_file(unsigned threads) {
    if (voc_) return;
    voc_ = std::make_shared<Vocabulary>(Vocabulary::load(s_.vocabulary, metric(), layout().layout_string()));
    state_ = kStateFile;
    reindex(threads);
  }

  Entry transform(const std::uint64_t* rows, std::size_t n) const {
    Entry e;
    std::vector<std::uint32_t> nodes;
    voc_->transform(metric(), rows, n, s_.weighting, s_.scoring, e.v, nullptr, direct_level(), &nodes);
    e.direct.resize(n);
    for (std::size_t i = 0; i < n; ++i) e.direct[i] = {nodes[i], static_cast<std::uint32_t>(i)};
    std::sort(e.direct.begin(), e.direct.end());
    return e;
  }

  void append(std::uint32_t image, const Entry& e) {
    for (const auto& [word, w] : e.v) inv_[word].push_back({image, w});
    direct_.insert(direct_.end(), e.direct.begin(), e.direct.end());
    words_per_image_.push_back(static_cast<std::uint32_t>(e.v.size()));
  }

  // Transforms every stored image with the current vocabulary (no training).
  void reindex(unsigned threads) {
    inv_.assign(voc_->words(), {});
    direct_.clear();
    words_per_image_.clear();
    const std::size_t n = offsets_.size() - 1;
    std::vector<Entry> entries(n);
    parallel_for(n, threads, [&](std::size_t i, unsigned) {
      entries[i] = transform(rows_.data() + offsets_[i] * R_, offsets_[i + 1] - offsets_[i]);
    });
    direct_.reserve(rows_.size() / R_);
    for (std::size_t i = 0; i < n; ++i) append(static_cast<std::uint32_t>(i), entries[i]);
  }

  Settings s_;
  std::size_t R_;
  std::shared_ptr<const Vocabulary> voc_;
  std::uint8_t state_ = kStateNone;
  std::uint64_t trained_on_ = 0;
  std::vector<std::uint64_t> rows_;     // every descriptor, image order, R_ words each
  std::vector<std::uint64_t> offsets_;  // image i's rows are [offsets_[i], offsets_[i + 1])
  std::vector<std::vector<Posting>> inv_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> direct_;  // aligned with the rows, per image sorted by node
  std::vector<std::uint32_t> words_per_image_;
};

std::vector<Hit> BowIndex::query(const ImageRecord& q, const QueryOptions& options) const {
  const std::string score_name = resolve_score(options.score);
  const std::size_t limit = std::min(options.limit, images().size());
  if (!voc_ || limit == 0 || q.size() == 0) return {};
  const BitMatrix rows = metric().pack(q);
  const std::size_t nq = rows.rows();
  const bool assoc = score_name == "associations";
  BowVector v;
  std::vector<std::uint32_t> nodes;
  voc_->transform(metric(), rows.data(), nq, s_.weighting, s_.scoring, v, nullptr, direct_level(),
                  assoc ? &nodes : nullptr);

  thread_local Scratch s;
  if (s.acc.size() < limit) {
    s.acc.resize(limit, 0.0);
    s.shared.resize(limit, 0);
  }
  struct Cleanup {
    Scratch& s;
    ~Cleanup() {
      for (std::uint32_t img : s.touched) {
        s.acc[img] = 0;
        s.shared[img] = 0;
      }
      s.touched.clear();
    }
  } cleanup{s};

  const Scoring sc = s_.scoring;
  const double leps = kl_log_epsilon();
  for (const auto& [word, a] : v) {
    for (const Posting& p : inv_[word]) {
      if (p.image >= limit) continue;
      const double b = p.weight;
      double add = 0;
      switch (sc) {
        case Scoring::l1:
          add = std::fabs(a) + std::fabs(b) - std::fabs(a - b);
          break;
        case Scoring::l2:
        case Scoring::dot:
          add = a * b;
          break;
        case Scoring::chi2:
          add = a * b / (a + b);
          break;
        case Scoring::kl:
          add = a * (leps - std::log(b));
          break;
        case Scoring::bhattacharyya:
          add = std::sqrt(a * b);
          break;
      }
      if (s.shared[p.image]++ == 0) s.touched.push_back(p.image);
      s.acc[p.image] += add;
    }
  }

  std::vector<Hit> hits;
  if (!assoc) {
    const double trust = vocabulary_trust();
    double kl_const = 0;
    if (sc == Scoring::kl)
      for (const auto& e : v) kl_const += e.second * (std::log(e.second) - leps);
    hits.reserve(s.touched.size());
    for (std::uint32_t img : s.touched) {
      const double acc = s.acc[img];
      double value = 0;
      switch (sc) {
        case Scoring::l1:
          value = acc / 2;
          break;
        case Scoring::l2:
          value = acc >= 1 ? 1.0 : 1.0 - std::sqrt(1.0 - acc);
          break;
        case Scoring::chi2:
          value = 2 * acc;
          break;
        case Scoring::kl:
          value = std::exp(-(kl_const + acc));
          break;
        case Scoring::bhattacharyya:
        case Scoring::dot:
          value = acc;
          break;
      }
      value *= trust;
      if (value > 0) hits.push_back({img, value, s.shared[img]});
    }
    return hits;
  }

  // Associations inside direct-index nodes.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> qd(nq);
  for (std::size_t i = 0; i < nq; ++i) qd[i] = {nodes[i], static_cast<std::uint32_t>(i)};
  std::sort(qd.begin(), qd.end());
  std::vector<std::uint32_t> candidates(s.touched);
  std::sort(candidates.begin(), candidates.end());
  std::vector<std::uint32_t> found(candidates.size(), 0);
  const Metric& m = metric();
  const std::uint32_t threshold = options.threshold;
  parallel_for(candidates.size(), std::max(1U, options.threads), [&](std::size_t c, unsigned) {
    const std::uint32_t img = candidates[c];
    const std::size_t b0 = offsets_[img], b1 = offsets_[img + 1];
    const std::uint64_t* base = rows_.data() + b0 * R_;
    std::size_t a = 0, b = b0;
    std::uint32_t count = 0;
    while (a < qd.size() && b < b1) {
      const std::uint32_t na = qd[a].first, nb = direct_[b].first;
      if (na < nb) {
        ++a;
      } else if (nb < na) {
        ++b;
      } else {
        std::size_t a2 = a, b2 = b;
        while (a2 < qd.size() && qd[a2].first == na) ++a2;
        while (b2 < b1 && direct_[b2].first == na) ++b2;
        for (std::size_t x = a; x < a2; ++x) {
          const std::uint64_t* qrow = rows.row(qd[x].second);
          std::uint32_t best = std::numeric_limits<std::uint32_t>::max(), second = best;
          for (std::size_t y = b; y < b2; ++y) {
            const std::uint32_t d = m.distance(qrow, base + std::size_t{direct_[y].second} * R_);
            if (d < best) {
              second = best;
              best = d;
            } else if (d < second) {
              second = d;
            }
          }
          const bool ratio = second == std::numeric_limits<std::uint32_t>::max() ||
                             static_cast<double>(best) < kRatio * static_cast<double>(second);
          if (best <= threshold && ratio) ++count;
        }
        a = a2;
        b = b2;
      }
    }
    found[c] = count;
  });
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    if (found[c] == 0) continue;
    const std::uint32_t img = candidates[c];
    hits.push_back({img, static_cast<double>(found[c]) / static_cast<double>(images()[img].descriptors), found[c]});
  }
  return hits;
}

std::uint64_t BowIndex::memory_bytes() const {
  std::uint64_t bytes = rows_.capacity() * 8 + offsets_.capacity() * 8 + direct_.capacity() * 8 +
                        words_per_image_.capacity() * 4 + inv_.capacity() * sizeof(std::vector<Posting>);
  for (const auto& l : inv_) bytes += l.capacity() * sizeof(Posting);
  if (voc_) bytes += voc_->memory_bytes();
  return bytes;
}

nlohmann::json BowIndex::stats() const {
  std::size_t used = 0;
  for (const auto& l : inv_)
    if (!l.empty()) ++used;
  double mean = 0;
  for (std::uint32_t w : words_per_image_) mean += w;
  if (!words_per_image_.empty()) mean /= static_cast<double>(words_per_image_.size());
  const char* source = state_ == kStateFile ? "file" : state_ == kStateDatabase ? "database" : "none";
  nlohmann::json j = {{"vocabulary_source", source},
                      {"images", images().size()},
                      {"direct_level", direct_level()},
                      {"mean_words_per_image", mean},
                      {"used_words", used}};
  if (voc_) {
    j["k"] = voc_->k();
    j["levels"] = voc_->levels();
    j["nodes"] = voc_->nodes();
    j["words"] = voc_->words();
  }
  if (state_ == kStateFile) j["vocabulary_file"] = s_.vocabulary;
  if (state_ == kStateDatabase) j["trained_on_descriptors"] = trained_on_;
  return j;
}

void BowIndex::save_payload(PayloadWriter& out) const {
  out.put(static_cast<std::uint32_t>(R_));
  out.put(state_);
  out.put(trained_on_);
  if (voc_) voc_->write(out);
  out.write(rows_.data(), rows_.size() * 8);
}

void BowIndex::load_payload(PayloadReader& in) {
  const auto r = in.get<std::uint32_t>("bow payload");
  if (r != R_) in.fail("bow payload: row words " + std::to_string(r) + ", the layout needs " + std::to_string(R_));
  const auto state = in.get<std::uint8_t>("bow payload");
  if (state > kStateFile) in.fail("bow payload: vocabulary state " + std::to_string(state) + " is not 0, 1 or 2");
  if (state == kStateFile && s_.vocabulary.empty())
    in.fail("bow payload: vocabulary state 2 (from a file) but the parameter vocabulary is empty");
  if (state == kStateDatabase && !s_.vocabulary.empty())
    in.fail("bow payload: vocabulary state 1 (trained on the database) but the parameter vocabulary names a file");
  const auto trained_on = in.get<std::uint64_t>("bow payload");
  if (state != kStateDatabase && trained_on != 0)
    in.fail("bow payload: trained-on count " + std::to_string(trained_on) + " must be 0 for vocabulary state " +
            std::to_string(state));
  if (trained_on > descriptors())
    in.fail("bow payload: trained-on count " + std::to_string(trained_on) + " exceeds the image table's " +
            std::to_string(descriptors()) + " descriptors");
  if (state == kStateDatabase && trained_on == 0) in.fail("bow payload: a vocabulary trained on 0 descriptors");
  std::shared_ptr<Vocabulary> voc;
  if (state != kStateNone) {
    voc = std::make_shared<Vocabulary>(Vocabulary::read(in));
    voc->check_layout(metric(), layout().layout_string(), in.name() + ": bow payload");
  }
  std::vector<std::uint64_t> rows;
  in.get_vector(rows, descriptors() * R_, "bow payload rows");
  std::vector<std::uint64_t> valid(R_, 0);
  for (const Segment& g : metric().segments())
    for (std::uint32_t b = 0; b < g.bits; ++b) valid[g.word + b / 64] |= std::uint64_t{1} << (b % 64);
  for (std::size_t i = 0; i < rows.size(); ++i)
    if ((rows[i] & ~valid[i % R_]) != 0)
      in.fail("bow payload: row " + std::to_string(i / R_) + " has padding bits set");
  rows_ = std::move(rows);
  offsets_.assign(1, 0);
  for (const ImageInfo& im : images()) offsets_.push_back(offsets_.back() + im.descriptors);
  state_ = state;
  trained_on_ = trained_on;
  voc_ = std::move(voc);
  inv_.clear();
  direct_.clear();
  words_per_image_.clear();
  if (voc_) reindex(1);
}

}  // namespace

Method method() {
  Method m;
  m.name = "bow";
  m.scores = {"vocabulary", "associations"};
  m.summary =
      "bag of binary words (Galvez-Lopez & Tardos 2012, DBoW2): vocabulary tree, tf-idf vectors, inverted index";
  m.params = {
      {"k", Param::Type::integer, 10, 2, 64, false, "branching factor of the vocabulary tree", {}, {}},
      {"levels", Param::Type::integer, 6, 1, 10, false, "depth of the vocabulary tree", {}, {}},
      {"weighting", Param::Type::choice, 0, 0, 0, false, "word weights", {"tfidf", "tf", "idf", "binary"}, "tfidf"},
      {"scoring",
       Param::Type::choice,
       0,
       0,
       0,
       false,
       "vocabulary score",
       {"l1", "l2", "chi2", "kl", "bhattacharyya", "dot"},
       "l1"},
      {"direct",
       Param::Type::integer,
       -1,
       -1,
       10,
       false,
       "depth of the direct index's nodes (root 0; -1 = levels - 2; deeper than levels = levels)",
       {},
       {}},
      {"vocabulary",
       Param::Type::path,
       0,
       0,
       0,
       false,
       "vocabulary file (binary or ORB-SLAM text); empty = train on the database in train()",
       {},
       ""},
      {"seed", Param::Type::integer, 0, 0, static_cast<double>(kMaxSeed), false, "seed of the vocabulary training", {}, {}},
      {"min_train",
       Param::Type::integer,
       0,
       0,
       9007199254740991.0,
       false,
       "a vocabulary trained on n < min_train descriptors (in place, or a file that records n) scales its "
       "vocabulary scores by n / min_train (auto = k^(levels-1); 0 = never)",
       {"auto"},
       "auto"},
      {"retrain",
       Param::Type::real,
       2,
       1,
       1e9,
       true,
       "retrain the vocabulary when the database holds this many times the descriptors it was trained on",
       {},
       {}},
  };
  // Index files written before min_train read with 0: their vocabulary scores stay as written.
  for (Param& p : m.params)
    if (p.key == "min_train") p.stored_absent = 0;
  m.create = [](const nlohmann::json& p, const Header& layout) -> std::unique_ptr<Index> {
    const TrainOptions t = train_options(p);
    Settings s;
    s.k = t.k;
    s.levels = t.levels;
    s.weighting = t.weighting;
    s.scoring = t.scoring;
    s.seed = t.seed;
    s.direct = p.at("direct").get<std::int64_t>();
    s.vocabulary = p.at("vocabulary").get<std::string>();
    const nlohmann::json& mt = p.at("min_train");
    s.min_train = mt.is_string() ? -1 : mt.get<std::int64_t>();  // "auto", the one word it takes
    s.retrain = p.at("retrain").get<double>();
    return std::make_unique<BowIndex>(layout, std::move(s));
  };
  return m;
}

TrainOptions train_options(const nlohmann::json& p, unsigned threads, ProgressFn progress) {
  TrainOptions o;
  o.k = static_cast<std::uint32_t>(p.at("k").get<std::int64_t>());
  o.levels = static_cast<std::uint32_t>(p.at("levels").get<std::int64_t>());
  o.weighting = parse_weighting(p.at("weighting").get<std::string>());
  o.scoring = parse_scoring(p.at("scoring").get<std::string>());
  o.seed = static_cast<std::uint64_t>(p.at("seed").get<std::int64_t>());
  o.threads = threads;
  o.progress = std::move(progress);
  return o;
}

}  // namespace vpr::search::bow

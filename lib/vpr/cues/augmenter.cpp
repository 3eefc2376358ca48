// Implements formats/cues.md sec. 4 (layout of added cues) and sec. 6 (range checks and clamping).
#include <vpr/cues/augmenter.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <optional>
#include <set>

#include <vpr/core/parallel.hpp>
#include <vpr/cues/embedding.hpp>
#include <vpr/cues/sources.hpp>

namespace vpr::cues {

namespace {

std::string num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

std::string keypoint_text(std::size_t i, const Keypoint& k) {
  return "keypoint " + std::to_string(i) + " (x=" + num(static_cast<double>(k.x)) +
         ", y=" + num(static_cast<double>(k.y)) + ")";
}

// The map pixel of a keypoint coordinate in [0, length): the nearest pixel centre (pixel centres
// are at integer coordinates), the last half pixel belonging to the last pixel.
std::uint32_t pixel_of(float x, std::uint32_t length) {
  if (!(x >= 0.0F)) return 0;
  const double p = std::floor(static_cast<double>(x) + 0.5);
  return static_cast<std::uint32_t>(std::min(p, static_cast<double>(length - 1)));
}

}  // namespace

std::string to_string(OutOfRange policy) { return policy == OutOfRange::error ? "error" : "clamp"; }

OutOfRange parse_out_of_range(const std::string& text, const std::string& what) {
  if (text == "error") return OutOfRange::error;
  if (text == "clamp") return OutOfRange::clamp;
  throw UsageError(what + ": '" + text + "' is neither 'error' nor 'clamp'");
}

void AugmentStats::add(const AugmentStats& other) {
  images += other.images;
  keypoints += other.keypoints;
  if (clamped.size() < other.clamped.size()) clamped.resize(other.clamped.size(), 0);
  for (std::size_t k = 0; k < other.clamped.size(); ++k) clamped[k] += other.clamped[k];
}

struct Augmenter::Cue {
  CueSpec spec;
  CueLayout layout;
  Mode mode = Mode::append;
  std::optional<PathPattern> map;  // label/depth from maps
  std::optional<PathPattern> key;  // column: row key
  std::size_t read_channel = 0;    // label/depth without map: input channel
  std::size_t write_channel = 0;   // label/depth with map: output channel
  std::unique_ptr<KcTableCache> kc;
  std::shared_ptr<const ColumnTable> table;
};

Augmenter::Augmenter(const Header& input, AugmentOptions options, const std::string& input_name)
    : in_(input), out_(input), opt_(std::move(options)) {
  if (opt_.cues.empty()) throw UsageError("no cue given (--cue SPEC, e.g. --cue kc:9x9)");
  std::set<std::string> given;
  for (const auto& spec : opt_.cues)
    if (!given.insert(spec.name).second)
      throw UsageError("cue '" + spec.name + "' is asked for twice; give one of them another name with name=...");

  std::uint64_t descriptor_bits = in_.descriptor_bits, cue_bits = in_.cue_bits;
  for (const auto& spec : opt_.cues) {
    for (const auto& existing : in_.cues)
      if (existing.name == spec.name)
        throw LayoutError(input_name + ": cue '" + spec.name + "' is already in the set (" + existing.spec + ", " +
                          std::to_string(existing.bits) + " bits, weight " + std::to_string(existing.weight) + ", " +
                          existing.mode +
                          "); give the new cue another name with name=..., or augment the set it was "
                          "made from");
    auto cue = std::make_unique<Cue>();
    cue->spec = spec;
    cue->mode = spec.mode.value_or(opt_.mode);
    const std::uint32_t weight = spec.weight.value_or(opt_.weight);
    const std::uint32_t bits = spec.bits();
    CueLayout& l = cue->layout;
    l.name = spec.name;
    l.spec = spec.canonical(weight, cue->mode);
    l.bits = bits;
    l.weight = weight;
    l.mode = to_string(cue->mode);
    l.params = spec.params();
    if (cue->mode == Mode::append) {
      l.offset = static_cast<std::uint32_t>(std::min<std::uint64_t>(descriptor_bits, kMaxBits));
      descriptor_bits += std::uint64_t{bits} * weight;
    } else {
      l.offset = static_cast<std::uint32_t>(std::min<std::uint64_t>(cue_bits, kMaxBits));
      cue_bits += bits;
    }
    if (descriptor_bits > kMaxBits)
      throw LayoutError("cue '" + spec.name + "': " + std::to_string(weight) + " copies of " + std::to_string(bits) +
                        " bits make the descriptors " + std::to_string(descriptor_bits) + " bits wide, more than the " +
                        std::to_string(kMaxBits) + " a set may have (lower the weight, or use mode=weighted)");
    if (cue_bits > kMaxBits)
      throw LayoutError("cue '" + spec.name + "': the cue bits would be " + std::to_string(cue_bits) +
                        " bits wide, more than the " + std::to_string(kMaxBits) + " a set may have");
    scratch_words_ = std::max(scratch_words_, words_for(bits));

    switch (spec.kind) {
      case CueKind::kc:
        cue->kc = std::make_unique<KcTableCache>(spec.u_intervals, spec.v_intervals);
        break;
      case CueKind::label:
      case CueKind::depth: {
        const auto& values = out_.cue_values;
        const auto it = std::find(values.begin(), values.end(), spec.name);
        if (!spec.map.empty()) {
          if (it != values.end())
            throw LayoutError("cue '" + spec.name + "': the set has a '" + spec.name +
                              "' cue value channel already; leave out map= to embed those values, or give the cue "
                              "another name with name=...");
          cue->map.emplace(spec.map);
          cue->write_channel = values.size();
          out_.cue_values.push_back(spec.name);
        } else {
          const auto& in_values = in_.cue_values;
          const auto found = std::find(in_values.begin(), in_values.end(), spec.values);
          if (found == in_values.end()) {
            std::string have;
            for (const auto& v : in_values) have += (have.empty() ? "" : ", ") + v;
            throw LayoutError("cue '" + spec.name + "': no map= given and the set has no '" + spec.values +
                              "' cue value channel to take the values from (it has " +
                              (have.empty() ? std::string("none") : have) + "); give map=PATTERN or values=CHANNEL");
          }
          cue->read_channel = static_cast<std::size_t>(found - in_values.begin());
        }
        break;
      }
      case CueKind::column:
        cue->key.emplace(spec.key);
        cue->table = std::make_shared<const ColumnTable>(ColumnTable::load(spec.table, spec.columns));
        break;
    }
    out_.cues.push_back(cue->layout);
    cues_.push_back(std::move(cue));
  }
  out_.descriptor_bits = static_cast<std::uint32_t>(descriptor_bits);
  out_.cue_bits = static_cast<std::uint32_t>(cue_bits);
  validate(out_, "augmented header");
}

Augmenter::~Augmenter() = default;

const CueLayout& Augmenter::layout(std::size_t k) const { return cues_.at(k)->layout; }

const char* Augmenter::clamp_unit(std::size_t k) const {
  return cues_.at(k)->spec.kind == CueKind::column ? "images" : "keypoints";
}

ImageRecord Augmenter::apply(ImageRecord r, const std::string& context, AugmentStats& stats) const {
  const std::size_t n = r.size();
  const std::string where = context + " (image '" + r.name + "')";
  const bool clamp = opt_.out_of_range == OutOfRange::clamp;
  if (stats.clamped.size() < cues_.size()) stats.clamped.resize(cues_.size(), 0);
  ++stats.images;
  stats.keypoints += n;

  // Widen the descriptors and the cue bits; the old bits keep their places, the new ones are zero.
  if (out_.descriptor_bits != in_.descriptor_bits) {
    BitMatrix d(out_.descriptor_bits, n);
    const std::size_t words = r.descriptors.stride_words();
    for (std::size_t i = 0; i < n; ++i) std::copy_n(r.descriptors.row(i), words, d.row(i));
    r.descriptors = std::move(d);
  }
  if (out_.cue_bits != in_.cue_bits) {
    BitMatrix c(out_.cue_bits, n);
    if (in_.cue_bits > 0) {
      const std::size_t words = r.cue_bits.stride_words();
      for (std::size_t i = 0; i < n; ++i) std::copy_n(r.cue_bits.row(i), words, c.row(i));
    }
    r.cue_bits = std::move(c);
  }
  const std::size_t c_in = in_.cue_values.size(), c_out = out_.cue_values.size();
  std::vector<float> in_values;
  if (c_out != c_in) {
    in_values = std::move(r.cue_values);
    r.cue_values.assign(n * c_out, 0.0F);
    for (std::size_t i = 0; i < n; ++i)
      std::copy_n(in_values.begin() + static_cast<std::ptrdiff_t>(i * c_in), c_in,
                  r.cue_values.begin() + static_cast<std::ptrdiff_t>(i * c_out));
  }
  auto input_value = [&](std::size_t i, std::size_t channel) { return r.cue_values[i * c_out + channel]; };

  std::vector<std::uint64_t> scratch(scratch_words_, 0);
  for (std::size_t k = 0; k < cues_.size(); ++k) {
    const Cue& cue = *cues_[k];
    const CueSpec& s = cue.spec;
    const CueLayout& l = cue.layout;
    const std::string cue_where = where + ": " + s.name;
    auto write = [&](std::size_t i) {
      if (cue.mode == Mode::append)
        put_copies(r.descriptors.row(i), l.offset, scratch.data(), l.bits, l.weight);
      else
        copy_bits(r.cue_bits.row(i), l.offset, scratch.data(), l.bits);
    };
    auto out_of_range = [&](std::size_t i, const std::string& msg) {
      if (!clamp)
        throw FormatError(where + ": " + keypoint_text(i, r.keypoints[i]) + ": " + s.name + ": " + msg +
                          " (--out-of-range clamp clamps it)");
      ++stats.clamped[k];
    };
    auto image_range = [&] {
      return "outside the image [0, " + std::to_string(r.width) + ") x [0, " + std::to_string(r.height) + ")";
    };

    switch (s.kind) {
      case CueKind::kc: {
        if (r.width == 0 || r.height == 0)
          throw FormatError(cue_where + ": the record has no image size (" + std::to_string(r.width) + "x" +
                            std::to_string(r.height) + "); keypoint coordinates need it");
        const auto table = cue.kc->get(r.width, r.height);
        for (std::size_t i = 0; i < n; ++i) {
          bool ok = true;
          const auto [iu, iv] = table->locate(r.keypoints[i].x, r.keypoints[i].y, &ok);
          if (!ok) out_of_range(i, image_range());
          table->put(scratch.data(), 0, iu, iv);
          write(i);
        }
        break;
      }
      case CueKind::label:
      case CueKind::depth: {
        const bool is_label = s.kind == CueKind::label;
        std::optional<ImageMap> map;
        std::string map_path;
        if (cue.map) {
          map_path = cue.map->expand(r.name);
          try {
            map = ImageMap::load(map_path, is_label ? MapKind::label : MapKind::depth, opt_.limits);
          } catch (const IoError& e) {
            throw IoError(cue_where + ": " + e.what());
          } catch (const FormatError& e) {
            throw FormatError(cue_where + ": " + e.what());
          }
          if (map->width() != r.width || map->height() != r.height)
            throw FormatError(cue_where + ": " + map_path + ": the map is " + std::to_string(map->width()) + "x" +
                              std::to_string(map->height()) + " pixels, the image " + std::to_string(r.width) + "x" +
                              std::to_string(r.height));
        }
        for (std::size_t i = 0; i < n; ++i) {
          const Keypoint& kp = r.keypoints[i];
          double value = 0;
          bool clamped_here = false;
          if (map) {
            const bool inside = kp.x >= 0.0F && static_cast<double>(kp.x) < r.width && kp.y >= 0.0F &&
                                static_cast<double>(kp.y) < r.height;
            if (!inside) {
              out_of_range(i, image_range());
              clamped_here = true;
            }
            value = map->at(pixel_of(kp.x, r.width), pixel_of(kp.y, r.height));
            if (!is_label) value *= s.scale;
          } else {
            value = static_cast<double>(input_value(i, cue.read_channel));
          }
          double embedded = value;
          std::uint32_t code = 0;
          if (is_label) {
            if (value != std::floor(value))
              throw FormatError(where + ": " + keypoint_text(i, kp) + ": " + s.name + ": label " + num(value) +
                                " is not a whole number");
            if (value < 0 || value >= s.classes) {
              if (!clamped_here)
                out_of_range(i, "label " + num(value) + " is not below " + std::to_string(s.classes) +
                                    (value < 0 ? " or is negative" : ""));
              embedded = value < 0 ? 0.0 : static_cast<double>(s.classes - 1);
            }
            code = static_cast<std::uint32_t>(embedded);
            put_one_hot(scratch.data(), 0, s.classes, code);
          } else {
            const double lo = s.min[0], hi = s.max[0];
            if (!(value >= lo && value < hi)) {
              if (!clamped_here)
                out_of_range(i, "depth " + num(value) + " is outside [" + num(lo) + ", " + num(hi) + ")" +
                                    (map ? " in " + map_path : std::string()));
              embedded = value >= hi ? hi : lo;  // NaN and -inf to the near end
            }
            code = embedded >= hi ? s.intervals[0] - 1 : interval_index((embedded - lo) / (hi - lo), s.intervals[0]);
            put_thermometer(scratch.data(), 0, s.intervals[0], code);
          }
          if (map) r.cue_values[i * c_out + cue.write_channel] = static_cast<float>(embedded);
          write(i);
        }
        break;
      }
      case CueKind::column: {
        const std::string key = cue.key->expand(r.name);
        const std::vector<double>* row = cue.table->find(key);
        if (!row)
          throw FormatError(cue_where + ": " + cue.table->path() + " has no row for '" + key + "'" +
                            (s.key == "{path}" ? std::string() : " (key=" + s.key + ")"));
        std::size_t at = 0;
        bool clamped_image = false;
        for (std::size_t c = 0; c < s.columns.size(); ++c) {
          const double v = (*row)[c], lo = s.min[c], hi = s.max[c];
          double embedded = v;
          if (!(v >= lo && v < hi)) {
            if (!clamp)
              throw FormatError(cue_where + ": column '" + s.columns[c] + "' = " + num(v) + " (" + cue.table->path() +
                                ") is outside [" + num(lo) + ", " + num(hi) + ") (--out-of-range clamp clamps it)");
            clamped_image = true;
            embedded = v >= hi ? hi : lo;
          }
          const std::uint32_t code =
              embedded >= hi ? s.intervals[c] - 1 : interval_index((embedded - lo) / (hi - lo), s.intervals[c]);
          put_thermometer(scratch.data(), at, s.intervals[c], code);
          at += s.intervals[c] - 1;
        }
        if (clamped_image) ++stats.clamped[k];
        for (std::size_t i = 0; i < n; ++i) write(i);
        break;
      }
    }
  }
  return r;
}

AugmentStats augment_stream(io::DescriptorReader& reader, io::DescriptorWriter& writer, const Augmenter& augmenter,
                            unsigned threads, const ProgressFn& progress) {
  AugmentStats total;
  total.clamped.assign(augmenter.added(), 0);
  const auto count = reader.image_count();
  std::uint64_t done = 0;
  auto context = [&](std::uint64_t index) { return reader.name() + ": record " + std::to_string(index); };

  if (threads <= 1) {
    ImageRecord in;
    for (std::uint64_t i = 0; reader.next(in); ++i) {
      AugmentStats s;
      const ImageRecord out = augmenter.apply(std::move(in), context(i), s);
      in = ImageRecord();
      writer.write(out);
      total.add(s);
      if (progress) progress(++done, count);
    }
    return total;
  }

  // Workers read batches of records in input order and augment them in parallel; this thread
  // writes them in the same order. Batches amortise the hand-offs between threads over several
  // small records.
  struct Batch {
    std::vector<ImageRecord> records;
    std::uint64_t first = 0;  // the input index of records[0]
    AugmentStats stats;
    std::exception_ptr read_error;  // after the records: they are written first
  };
  constexpr std::size_t kBatchRecords = 8;
  constexpr std::size_t kBatchKeypoints = 8192;
  std::uint64_t read = 0;  // records read so far
  bool exhausted = false;
  parallel_ordered_stream<Batch>(
      threads,
      [&](Batch& batch) {
        if (exhausted) return false;
        batch.first = read;
        std::size_t keypoints = 0;
        while (batch.records.size() < kBatchRecords && keypoints < kBatchKeypoints) {
          ImageRecord record;
          try {
            if (!reader.next(record)) {
              exhausted = true;
              break;
            }
          } catch (...) {
            batch.read_error = std::current_exception();
            exhausted = true;
            break;
          }
          keypoints += record.size();
          batch.records.push_back(std::move(record));
          ++read;
        }
        return !batch.records.empty() || batch.read_error != nullptr;
      },
      [&](Batch& batch) {
        for (std::size_t i = 0; i < batch.records.size(); ++i)
          batch.records[i] = augmenter.apply(std::move(batch.records[i]), context(batch.first + i), batch.stats);
      },
      [&](Batch&& batch) {
        for (const auto& r : batch.records) {
          writer.write(r);
          if (progress) progress(++done, count);
        }
        total.add(batch.stats);
        if (batch.read_error) std::rethrow_exception(batch.read_error);
      });
  return total;
}

}  // namespace vpr::cues

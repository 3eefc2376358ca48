// vpr-inspect: show, summarise, check and re-encode descriptor sets (docs/vpr-inspect.md).
#include "inspect.hpp"

#include <cstdio>
#include <iostream>
#include <set>

#include <vpr/cli/tool.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/summary.hpp>
#include <vpr/search/index_file.hpp>

namespace vpr::tools {

namespace {

struct InspectOptions {
  std::string input = "-";
  bool summary = false;
  bool json = false;
  bool dump = false;
  bool from_text = false;
  bool check = false;
};

std::string fmt(double v, int digits = 3) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string mmm(const MinMedianMax& m, int digits) {
  return fmt(m.min, digits) + " / " + fmt(m.median, digits) + " / " + fmt(m.max, digits);
}

void print_summary(const io::DescriptorReader& reader, const SetSummary& s, bool as_json) {
  const Header& h = reader.header();
  if (as_json) {
    nlohmann::json j = to_json(s);
    j["file"] = reader.name();
    j["encoding"] = io::to_string(reader.encoding());
    j["version"] = reader.version().str();
    j["descriptor"] = {{"type", h.descriptor}, {"bits", h.descriptor_bits}, {"base_bits", h.base_bits}};
    j["augmented_bits"] = h.augmented_bits();
    j["cue_bits"] = h.cue_bits;
    j["cues"] = to_json(h)["cues"];
    j["cue_values"] = h.cue_values;
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::cout << "file:                " << reader.name() << " (" << io::to_string(reader.encoding()) << ", version "
            << reader.version().str() << ")\n";
  std::cout << "descriptor:          " << h.descriptor << ", " << h.descriptor_bits << " bits stored (" << h.base_bits
            << " base), " << h.augmented_bits() << " augmented\n";
  if (h.cues.empty()) {
    std::cout << "cues:                none\n";
  } else {
    for (std::size_t i = 0; i < h.cues.size(); ++i) {
      const auto& c = h.cues[i];
      std::cout << (i == 0 ? "cues:                " : "                     ") << c.spec << ": " << c.bits
                << " bits, weight " << c.weight << ", " << c.mode << " at bit " << c.offset << "\n";
    }
  }
  if (h.cue_bits > 0) std::cout << "cue bits:            " << h.cue_bits << "\n";
  if (!h.cue_values.empty()) {
    std::string names;
    for (const auto& n : h.cue_values) names += (names.empty() ? "" : ", ") + n;
    std::cout << "cue values:          " << names << "\n";
  }
  std::cout << "images:              " << s.images << "\n";
  std::cout << "descriptors:         " << s.descriptors << "\n";
  std::cout << "keypoints per image: " << mmm(s.keypoints_per_image, 0) << " (min / median / max)\n";
  if (s.descriptors > 0) {
    std::cout << "ones per bit:        " << mmm(s.ones, 3) << " (min / median / max over " << h.descriptor_bits
              << " bits)\n";
    if (h.base_bits != h.descriptor_bits)
      std::cout << "ones per base bit:   " << mmm(s.ones_base, 3) << " (over the " << h.base_bits << " base bits)\n";
    std::cout << "constant bits:       " << s.constant_bits << "\n";
  }
  std::cout << "history:             ";
  if (h.history.empty()) std::cout << "none\n";
  for (std::size_t i = 0; i < h.history.size(); ++i)
    std::cout << (i == 0 ? "" : "                     ") << h.history[i].time << " " << h.history[i].program << " "
              << h.history[i].version << "\n";
}

void print_index_summary(const nlohmann::json& j, const Header& h) {
  std::cout << "file:                " << j["file"].get<std::string>() << " (index, version "
            << j["version"].get<std::string>() << ")\n";
  std::cout << "method:              " << j["spec"].get<std::string>() << "\n";
  std::cout << "layout:              " << j["layout"].get<std::string>() << ", " << j["augmented_bits"]
            << " augmented bits\n";
  std::cout << "images:              " << j["images"] << "\n";
  std::cout << "descriptors:         " << j["descriptors"] << "\n";
  if (const nlohmann::json& s = j["shard"]; s["count"] != 1)
    std::cout << "shard:               " << s["index"] << " of " << s["count"] << " (database positions " << s["first"]
              << " on, of " << s["images"] << " images; digest " << s["digest"].get<std::string>() << ")\n";
  std::cout << "memory:              " << j["memory_bytes"] << " bytes ("
            << fmt(j["bytes_per_descriptor"].get<double>(), 1) << " per descriptor)\n";
  for (const auto& [key, value] : j["stats"].items()) {
    std::string label = key + ":";
    label.resize(std::max<std::size_t>(label.size() + 1, 21), ' ');
    std::cout << label << (value.is_string() ? value.get<std::string>() : value.dump()) << "\n";
  }
  std::cout << "history:             ";
  if (h.history.empty()) std::cout << "none\n";
  for (std::size_t i = 0; i < h.history.size(); ++i)
    std::cout << (i == 0 ? "" : "                     ") << h.history[i].time << " " << h.history[i].program << " "
              << h.history[i].version << "\n";
}

}  // namespace

int RunInspect(int argc, char** argv) {
  cli::Tool tool("vpr-inspect",
                 "Show, summarise, check and re-encode a descriptor set (stream, HDF5 or text), or show and\n"
                 "check an index file. Without options, prints the header as JSON.");
  InspectOptions opt;
  auto& app = tool.app();
  tool.add_input_option(opt.input);
  auto* summary = app.add_flag("--summary", opt.summary,
                               "print images, descriptors, keypoints per image, width, cue layout and the "
                               "fraction of ones per bit");
  app.add_flag("--json", opt.json, "with --summary: print the summary as JSON")->needs(summary);
  auto* dump = app.add_flag("--dump", opt.dump, "print the text form (JSON Lines; same as -O text)");
  app.add_flag("--from-text", opt.from_text, "the input must be the text form (fails otherwise); convert with -o");
  auto* check =
      app.add_flag("--check", opt.check, "read and validate everything; exit 0 if valid, 1 naming the first problem");
  tool.add_output_options("write the set re-encoded to this file ('-' = stdout); see -O");
  auto* output = app.get_option("--output");
  summary->excludes(dump)->excludes(check)->excludes(output);
  check->excludes(dump)->excludes(output);

  return tool.run(argc, argv, [&] {
    auto source = std::make_unique<io::ByteSource>(opt.input);
    if (search::is_index_file(source->peek(8))) {
      const std::string name = source->name();
      if (opt.dump || opt.from_text || app.count("--output") > 0 || app.count("--output-format") > 0)
        throw UsageError(name + " is an index file; --dump, --from-text, -o and -O apply to descriptor sets");
      // Loading checks everything (structure, counts, checksum), so --check is a load.
      const search::LoadedIndex loaded = search::load_index(*source);
      const nlohmann::json j = search::index_summary(loaded, name);
      if (opt.check)
        std::cout << name << ": ok: index " << j["spec"].get<std::string>() << ", " << j["images"] << " images, "
                  << j["descriptors"] << " descriptors of " << loaded.header.descriptor_bits << " bits (index "
                  << j["version"].get<std::string>() << ")\n";
      else if (opt.summary && !opt.json)
        print_index_summary(j, loaded.header);
      else if (opt.summary)
        std::cout << j.dump(2) << "\n";
      else
        std::cout << loaded.info.dump(2) << "\n";
      return;
    }
    auto reader = io::open_reader(std::move(source));
    if (opt.from_text && reader->encoding() != io::Encoding::text)
      throw FormatError(reader->name() + ": --from-text: the input is " + io::to_string(reader->encoding()) +
                        ", not the text form");
    const Header& header = reader->header();
    ImageRecord record;

    if (opt.summary) {
      SummaryAccumulator acc(header);
      auto bar = tool.progress("vpr-inspect", "images");
      std::uint64_t n = 0;
      while (reader->next(record)) {
        acc.add(record);
        bar.update(++n, reader->image_count());
      }
      bar.finish();
      print_summary(*reader, acc.result(), opt.json);
      return;
    }

    if (opt.check) {
      std::set<std::uint64_t> ids;
      UniqueNames names;
      std::uint64_t images = 0, descriptors = 0;
      while (reader->next(record)) {
        names.add(record.name, reader->name() + ": record " + std::to_string(images));
        if (!ids.insert(record.id).second)
          throw FormatError(reader->name() + ": record " + std::to_string(images) + " (image '" + record.name +
                            "'): id: " + std::to_string(record.id) + " is used by an earlier record");
        ++images;
        descriptors += record.size();
      }
      std::cout << reader->name() << ": ok: " << images << " images, " << descriptors << " descriptors of "
                << header.descriptor_bits << " bits (" << io::to_string(reader->encoding()) << " "
                << reader->version().str() << ")\n";
      return;
    }

    const bool reencode = opt.dump || app.count("--output") > 0 || app.count("--output-format") > 0;
    if (!reencode) {
      // Only the header is read (fast on any size); --check reads and validates the rest.
      std::cout << to_json(header).dump(2) << "\n";
      return;
    }

    // Re-encoding is lossless: no provenance entry is added, the header is kept as it is.
    if (opt.dump) tool.common().output_format = "text";
    auto writer = tool.open_output(header);
    auto bar = tool.progress("vpr-inspect", "images");
    std::uint64_t n = 0;
    while (reader->next(record)) {
      writer->write(record);
      bar.update(++n, reader->image_count());
    }
    writer->finish();
    bar.finish();
  });
}

}  // namespace vpr::tools

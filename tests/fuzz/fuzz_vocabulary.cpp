// Fuzz target 'vocabulary': vocabulary files (formats/vocabulary.md), binary and ORB-SLAM text, for
// 256-bit ORB descriptors. A vocabulary the reader accepts must come back equal from both writers
// (from the text format, whose lines carry no trained-on count, with the count 0).
#include "fuzz_target.hpp"

#include <filesystem>
#include <sstream>

#include <vpr/io/byte_io.hpp>
#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/metric.hpp>

namespace {

const vpr::Header& layout() {
  static const vpr::Header h = [] {
    vpr::Header x;
    x.descriptor = "orb";
    x.descriptor_bits = 256;
    x.base_bits = 256;
    return x;
  }();
  return h;
}

void read_only(vpr::fuzz::Bytes data) {
  static const vpr::search::Metric metric(layout());
  const vpr::fuzz::MemFile file(data);
  vpr::search::bow::Vocabulary::load(file.path(), metric, layout().layout_string());
}

}  // namespace

VPR_FUZZ_TARGET(vocabulary) {
  using vpr::search::bow::Vocabulary;
  static const vpr::search::Metric metric(layout());
  static const std::string layout_string = layout().layout_string();
  vpr::fuzz::check_refuses_long_line(data, &read_only, "vocabulary");
  const vpr::fuzz::MemFile file(data);
  const Vocabulary v = Vocabulary::load(file.path(), metric, layout_string);
  try {
    const std::string path = vpr::fuzz::scratch_path("round-trip.vocabulary");
    v.save(path);
    const Vocabulary binary = Vocabulary::load(path, metric, layout_string);
    std::filesystem::remove(path);
    vpr::fuzz::check(binary == v, "target vocabulary: the binary round trip changed the vocabulary");
    std::ostringstream text;
    v.write_text(text, metric);
    vpr::io::ByteSource in(vpr::io::ByteSource::InMemory{}, text.str(), "text round trip");
    const Vocabulary back = Vocabulary::read_text(in, metric, layout_string);
    vpr::fuzz::check(back.same_tree(v) && back.trained_on() == 0,
                     "target vocabulary: the text round trip changed the vocabulary");
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target vocabulary: a vocabulary the reader accepted does not round-trip: ") +
                    e.what());
  }
}

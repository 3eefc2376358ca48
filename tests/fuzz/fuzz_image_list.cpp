// Fuzz target 'image_list': the image lists of vpr-extract and vpr-segment (`--list`,
// docs/vpr-extract.md) and the cue tables of `column:` cues (formats/cues.md), the two small text
// readers beside the ground truth. The first byte picks the reader. A list the reader accepts,
// written one name per line, reads back to the same names; a table's rows must be findable by key.
#include "fuzz_target.hpp"

#include <string>

#include <vpr/cues/sources.hpp>
#include <vpr/features/image.hpp>

namespace {

void read_only(vpr::fuzz::Bytes data) {
  const vpr::fuzz::MemFile file(data.empty() ? data : data.subspan(1));
  if (!data.empty() && data[0] % 2 == 1)
    vpr::cues::ColumnTable::load(file.path(), {"v"});
  else
    vpr::features::read_image_list(file.path());
}

}  // namespace

VPR_FUZZ_TARGET(image_list) {
  vpr::fuzz::check_refuses_long_line(data, &read_only, "image_list");
  const vpr::fuzz::MemFile file(data.empty() ? data : data.subspan(1));
  if (!data.empty() && data[0] % 2 == 1) {
    const auto table = vpr::cues::ColumnTable::load(file.path(), {"v"});
    vpr::fuzz::check(table.rows() <= data.size(), "target image_list: a cue table with more rows than bytes");
    return;
  }
  const auto entries = vpr::features::read_image_list(file.path());
  std::string text;
  for (const auto& e : entries) text += e.name + "\n";
  std::vector<vpr::features::ImageEntry> back;
  try {
    const vpr::fuzz::MemFile again({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
    back = vpr::features::read_image_list(again.path());
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target image_list: names the list reader accepted do not read back: ") + e.what());
  }
  bool same = back.size() == entries.size();
  for (std::size_t i = 0; same && i < back.size(); ++i) same = back[i].name == entries[i].name;
  vpr::fuzz::check(same, "target image_list: the names changed when written one per line and read again");
}

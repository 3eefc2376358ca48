// The one validator of image names, wherever they enter (image lists and arguments, descriptor sets
// in every encoding, ground truth, rankings, cue tables), and the one way to show untrusted text in
// a message (formats/descriptor-set.md sec. 2: names are UTF-8, non-empty, without TAB, CR, LF or
// NUL, at most kMaxNameBytes bytes).
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <unordered_map>

namespace vpr {

// The longest image name any format accepts, in bytes (formats/descriptor-set.md sec. 2).
inline constexpr std::size_t kMaxNameBytes = 4096;

// True if `text` is well-formed UTF-8 (no overlong forms, surrogates or code points past U+10FFFF).
bool is_utf8(std::string_view text);

// Why `name` is not a valid image name ("is empty", "is not valid UTF-8", "contains a tab", ...,
// "is longer than 4096 bytes"), or an empty string if it is one.
std::string name_problem(std::string_view name);

// Throws FormatError("<where>: <what> '<name>' <problem>") if `name` is not a valid image name;
// `where` names the file and the line or record ("db.txt: line 3"), `what` the field ("image name",
// "reference name").
void check_name(std::string_view name, const std::string& where, const std::string& what = "image name");

// `text` fit for a message: bytes below 0x20, 0x7F, backslashes and bytes that are not part of
// well-formed UTF-8 are written as \t, \r, \n, \0, \\ or \xNN; at most `max_bytes` bytes of `text`
// are shown, then "... (N bytes)". A NUL inside a field does not cut the message short.
std::string printable(std::string_view text, std::size_t max_bytes = 200);

// Names are unique within a descriptor set (formats/descriptor-set.md sec. 2): rankings and ground
// truth refer to images by name. The one check, for every reader that relies on names (vpr-index,
// vpr-query, vpr-inspect --check): add() throws FormatError("<where>: image name 'x' was already
// used (<where it was first seen>); names are unique within a descriptor set ..."), and for a name
// that check_name refuses (an empty one included: records made in memory may have none).
class UniqueNames {
 public:
  void add(const std::string& name, const std::string& where);
  std::size_t size() const { return first_.size(); }

 private:
  std::unordered_map<std::string, std::string> first_;  // name -> where it was first seen
};

}  // namespace vpr

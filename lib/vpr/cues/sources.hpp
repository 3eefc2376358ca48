// Where cue values come from (formats/cues.md sec. 5): label and depth maps found through a path
// pattern derived from the record's image name, and tables of per-image values keyed by image name.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include <vpr/image/limits.hpp>

namespace vpr::cues {

// A path pattern with the placeholders {path} (the image name as recorded), {dir} (its folder, "."
// if none), {name} (its file name) and {stem} (the file name without its last extension); "{{" and
// "}}" stand for literal braces. Example: "labels/{dir}/{stem}.png" for "query/0000007.jpg" gives
// "labels/query/0000007.png".
class PathPattern {
 public:
  // Throws UsageError for an unknown placeholder or an unbalanced brace.
  explicit PathPattern(std::string pattern);
  const std::string& text() const { return text_; }
  std::string expand(const std::string& image_name) const;

 private:
  enum class Part { literal, path, dir, name, stem };
  std::string text_;
  std::vector<std::pair<Part, std::string>> parts_;
};

enum class MapKind {
  label,  // one channel of 8 or 16 bits: class ids
  depth,  // one channel of 8 or 16 bits (times the cue's scale) or 32/64-bit float
};

// A decoded single-channel map image (vpr::image, Mode::unchanged, so 16-bit PNG and float TIFF keep
// their values).
class ImageMap {
 public:
  // Throws IoError if `path` cannot be opened and FormatError if it is not a readable image (unknown
  // format, damaged, past `limits`) or not a single-channel image of a type `kind` accepts; both
  // name the path.
  static ImageMap load(const std::string& path, MapKind kind, const image::Limits& limits = {});
  std::uint32_t width() const { return width_; }
  std::uint32_t height() const { return height_; }
  // The value at column x, row y (x < width, y < height), as stored (no scale applied).
  double at(std::uint32_t x, std::uint32_t y) const;
  // "8-bit", "16-bit", "32-bit float", "64-bit float"
  const std::string& type_name() const { return type_name_; }

 private:
  std::shared_ptr<const void> mat_;  // the decoder's buffer (image::Pixels::owner)
  const unsigned char* data_ = nullptr;
  std::size_t step_ = 0;
  int depth_ = 0;
  std::uint32_t width_ = 0, height_ = 0;
  std::string type_name_;
};

// A table of per-image values (TSV, or CSV when the first line has no tab): the first line names
// the columns (a leading '#' is allowed), the first column is the key (the image name, or what the
// cue's key= pattern makes of it); later lines starting with '#' and blank lines are ignored. CSV
// fields may be double-quoted ("" for a quote inside).
class ColumnTable {
 public:
  // Reads `path`, keeping `columns` (in that order). Throws IoError if it cannot be read and
  // FormatError (file, line, column) for a missing column, a duplicate key, a short row, or a cell
  // of a wanted column that is not a finite number.
  static ColumnTable load(const std::string& path, const std::vector<std::string>& columns);
  // The wanted values of row `key` (one per wanted column), or nullptr.
  const std::vector<double>* find(const std::string& key) const;
  std::size_t rows() const { return rows_.size(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::unordered_map<std::string, std::vector<double>> rows_;
};

}  // namespace vpr::cues

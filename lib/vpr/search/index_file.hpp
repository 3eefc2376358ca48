// Saving and loading indexes (formats/index.md).
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index.hpp>

namespace vpr::search {

inline constexpr FormatVersion kIndexVersion{1, 3};

// True if `bytes` start with the index magic (sec. 1).
bool is_index_file(std::span<const std::uint8_t> bytes);

// Writes `index` to `path` ("-" = stdout) atomically. `header` is the layout with the provenance to
// record (its history); `build_seconds` goes into the header JSON.
void save_index(const Index& index, const Header& header, double build_seconds, const std::string& path);

struct LoadedIndex {
  std::unique_ptr<Index> index;
  Header header;        // the stored layout with its history
  nlohmann::json info;  // the header JSON (method, params, counts, build_seconds, ...)
  FormatVersion version;
};

// Reads an index file ("-" = stdin). Throws FormatError / TruncatedError / VersionError naming it.
LoadedIndex load_index(const std::string& path);
// The same on a source that is already open (and maybe peeked at, never read from).
LoadedIndex load_index(io::ByteSource& source);
// What vpr-inspect shows of an index file: file (`name`), kind "index", version, method, spec,
// params, layout, augmented_bits, images, descriptors, memory_bytes, bytes_per_descriptor, the
// method's stats and, if the file has it, build_seconds.
nlohmann::json index_summary(const LoadedIndex& loaded, const std::string& name);

}  // namespace vpr::search

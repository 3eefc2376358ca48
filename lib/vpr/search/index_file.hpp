// Saving and loading indexes (formats/index.md).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/shard.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/index.hpp>

namespace vpr::search {

inline constexpr FormatVersion kIndexVersion{1, 4};

// ShardInfo, kMaxShards and shard_block live in core (eval's merge reads them from rankings).
using vpr::kMaxShards;
using vpr::shard_block;
using vpr::ShardInfo;

// The digest of a database's image names (sec. 2.1), fed one name at a time in database order.
class ImageDigest {
 public:
  void add(const std::string& name);
  std::string hex() const;

 private:
  std::uint32_t crc_ = 0;
};

// The content digest of a database (sec. 2.1, 1.4), fed one record at a time in database order:
// CRC-32 of each record's descriptor-set payload without its id (descriptor-set.md, IMG1).
class ContentDigest {
 public:
  void add(const ImageRecord& record);
  std::string hex() const;

 private:
  std::uint32_t crc_ = 0;
};

// The shard of an index that holds the whole database: 0 of 1, digest of its image table.
ShardInfo whole_database(const std::vector<ImageInfo>& images);

// True if `bytes` start with the index magic (sec. 1).
bool is_index_file(std::span<const std::uint8_t> bytes);

// Writes `index` to `path` ("-" = stdout) atomically. `header` is the layout with the provenance to
// record (its history); `build_seconds` and `shard` (default: the whole database) go into the header
// JSON. Throws UsageError if `shard` does not fit the index's image count (sec. 2.1).
void save_index(const Index& index, const Header& header, double build_seconds, const std::string& path,
                const std::optional<ShardInfo>& shard = std::nullopt);
// The same into `sink` without committing it: several files that must appear together (vpr-index
// --shards) are written first and committed after (io::ByteSink::commit), so that a failure leaves
// none of them.
void write_index(const Index& index, const Header& header, double build_seconds, io::ByteSink& sink,
                 const std::optional<ShardInfo>& shard = std::nullopt);

struct LoadedIndex {
  std::unique_ptr<Index> index;
  Header header;        // the stored layout with its history
  nlohmann::json info;  // the header JSON (method, params, counts, build_seconds, ...)
  FormatVersion version;
  ShardInfo shard;  // the header's `shard`, or the whole database for files without it
};

// Reads an index file ("-" = stdin). Throws FormatError / TruncatedError / VersionError naming it.
LoadedIndex load_index(const std::string& path);
// The same on a source that is already open (and maybe peeked at, never read from).
LoadedIndex load_index(io::ByteSource& source);
// What vpr-inspect shows of an index file: file (`name`), kind "index", version, method, spec,
// params, layout, augmented_bits, images, descriptors, memory_bytes, bytes_per_descriptor, the
// method's stats, shard and, if the file has it, build_seconds.
nlohmann::json index_summary(const LoadedIndex& loaded, const std::string& name);

}  // namespace vpr::search

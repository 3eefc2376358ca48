// Which contiguous block of which database an index holds (formats/index.md sec. 2.1): written into
// index files by search, read back from rankings' metadata by eval's merge.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

namespace vpr {

// The most shards a database may have (formats/index.md sec. 2.1).
inline constexpr std::uint64_t kMaxShards = std::uint64_t{1} << 20;

struct ShardInfo {
  std::uint64_t index = 0;   // this shard's number, < count
  std::uint64_t count = 1;   // shards of the database
  std::uint64_t first = 0;   // database position of the shard's first image
  std::uint64_t images = 0;  // database images overall
  std::string digest;        // 8 hex digits: CRC-32 of every database image name, each followed by LF
  std::string content;       // 8 hex digits: CRC-32 of every database image's record (1.4); "" = not known
  nlohmann::json to_json() const;
  // The `shard` object of an index header or a ranking's metadata: every key of sec. 2.1 with its
  // type, the count in 1..kMaxShards, index < count and `first` the block's first position. Throws
  // FormatError("<where>: shard.<key> ..." or "<where>: <problem(held)>").
  static ShardInfo from_json(const nlohmann::json& j, const std::string& where,
                             std::optional<std::uint64_t> held = std::nullopt);
  // What breaks sec. 2.1's rules, or "": the count in 1..kMaxShards, index < count, `first` the
  // block's first position and, if given, `held` (the images the file holds) the block's size.
  std::string problem(std::optional<std::uint64_t> held) const;
  // The number of database images in this shard's block.
  std::uint64_t block_images() const;
  friend bool operator==(const ShardInfo&, const ShardInfo&) = default;
};

// The database positions [first, end) of shard `index` of `count` over `images` images: floor(I n / N)
// to floor((I + 1) n / N). Throws UsageError unless index < count.
std::pair<std::uint64_t, std::uint64_t> shard_block(std::uint64_t index, std::uint64_t count, std::uint64_t images);

}  // namespace vpr

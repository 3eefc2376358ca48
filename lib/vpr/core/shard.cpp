// formats/index.md sec. 2.1.
#include <vpr/core/shard.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/name.hpp>

namespace vpr {

namespace {

bool is_hex8(const std::string& s) {
  return s.size() == 8 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
}

}  // namespace

nlohmann::json ShardInfo::to_json() const {
  nlohmann::json j = {{"index", index}, {"count", count}, {"first", first}, {"images", images}, {"digest", digest}};
  if (!content.empty()) j["content"] = content;
  return j;
}

ShardInfo ShardInfo::from_json(const nlohmann::json& j, const std::string& where, std::optional<std::uint64_t> held) {
  const auto fail = [&](const std::string& what) { throw FormatError(where + ": shard" + what); };
  if (!j.is_object()) fail(" is not an object");
  ShardInfo s;
  for (auto [key, field] : {std::pair{"index", &s.index}, std::pair{"count", &s.count}, std::pair{"first", &s.first},
                            std::pair{"images", &s.images}}) {
    if (!j.contains(key) || !j[key].is_number_unsigned()) fail(std::string(".") + key + " is not an unsigned integer");
    *field = j[key].get<std::uint64_t>();
  }
  for (auto [key, field] : {std::pair{"digest", &s.digest}, std::pair{"content", &s.content}}) {
    if (!j.contains(key) && field == &s.content) continue;  // optional: written from 1.4 on
    if (!j.contains(key) || !j[key].is_string()) fail(std::string(".") + key + " is not a string");
    *field = j[key].get<std::string>();
    if (!is_hex8(*field)) fail(std::string(".") + key + " '" + printable(*field) + "' is not 8 lowercase hex digits");
  }
  if (const std::string problem = s.problem(held); !problem.empty()) throw FormatError(where + ": " + problem);
  return s;
}

std::string ShardInfo::problem(std::optional<std::uint64_t> held) const {
  if (count == 0 || count > kMaxShards)
    return "shard count " + std::to_string(count) + " is not in 1.." + std::to_string(kMaxShards);
  if (index >= count)
    return "shard " + std::to_string(index) + " of " + std::to_string(count) + " (shards are numbered from 0)";
  const auto [a, b] = shard_block(index, count, images);
  if (first != a || (held && *held != b - a))
    return "shard " + std::to_string(index) + " of " + std::to_string(count) + " over " + std::to_string(images) +
           " images holds positions " + std::to_string(a) + " to " + std::to_string(b) + " (exclusive), not " +
           (held ? std::to_string(first) + " and " + std::to_string(*held) + " images"
                 : "from " + std::to_string(first));
  return {};
}

std::uint64_t ShardInfo::block_images() const {
  const auto [a, b] = shard_block(index, count, images);
  return b - a;
}

std::pair<std::uint64_t, std::uint64_t> shard_block(std::uint64_t index, std::uint64_t count, std::uint64_t images) {
  if (count == 0 || count > kMaxShards || index >= count)
    throw UsageError("shard " + std::to_string(index) + " of " + std::to_string(count) + " does not exist");
  // floor(i n / N) = i q + floor(i r / N) with n = q N + r: no overflow, as i r < N^2 <= 2^40.
  const std::uint64_t q = images / count, r = images % count;
  const auto at = [&](std::uint64_t i) { return i * q + i * r / count; };
  return {at(index), at(index + 1)};
}

}  // namespace vpr

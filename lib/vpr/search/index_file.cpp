// formats/index.md sec. 1-3 and 5; the payloads (sec. 4) belong to the methods.
#include <vpr/search/index_file.hpp>

#include <array>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/search/payload.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::search {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic{0x89, 'V', 'P', 'R', 'I', 'X', '\r', '\n'};
constexpr std::array<char, 4> kEndTag{'E', 'N', 'D', '!'};
constexpr std::uint32_t kMaxHeaderBytes = 64U << 20;
constexpr std::uint32_t kMaxNameLength = 64U << 10;  // read bound; names are then checked by check_name

}  // namespace

void ImageDigest::add(const std::string& name) {
  crc_ = io::crc32_update(crc_, name.data(), name.size());
  crc_ = io::crc32_update(crc_, "\n", 1);
}

namespace {

std::string hex8(std::uint32_t crc) {
  char text[9];
  std::snprintf(text, sizeof text, "%08x", static_cast<unsigned>(crc));
  return text;
}

}  // namespace

std::string ImageDigest::hex() const { return hex8(crc_); }

void ContentDigest::add(const ImageRecord& r) {
  const auto put = [&](const auto& value) { crc_ = io::crc32_update(crc_, &value, sizeof value); };
  put(static_cast<std::uint32_t>(r.name.size()));
  crc_ = io::crc32_update(crc_, r.name.data(), r.name.size());
  put(r.width);
  put(r.height);
  put(static_cast<std::uint32_t>(r.size()));
  for (const Keypoint& k : r.keypoints) {
    for (const float v : {k.x, k.y, k.size, k.angle, k.response}) put(v);
    put(k.octave);
  }
  const auto desc = r.descriptors.to_bytes();
  crc_ = io::crc32_update(crc_, desc.data(), desc.size());
  crc_ = io::crc32_update(crc_, r.cue_values.data(), r.cue_values.size() * sizeof(float));
  const auto cue = r.cue_bits.to_bytes();
  crc_ = io::crc32_update(crc_, cue.data(), cue.size());
}

std::string ContentDigest::hex() const { return hex8(crc_); }

ShardInfo whole_database(const std::vector<ImageInfo>& images) {
  ImageDigest digest;
  for (const ImageInfo& image : images) digest.add(image.name);
  return {0, 1, 0, images.size(), digest.hex(), {}};
}

bool is_index_file(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= kMagic.size() && std::memcmp(bytes.data(), kMagic.data(), kMagic.size()) == 0;
}

void save_index(const Index& index, const Header& header, double build_seconds, const std::string& path,
                const std::optional<ShardInfo>& shard) {
  io::ByteSink sink(path);
  write_index(index, header, build_seconds, sink, shard);
  sink.commit();
}

void write_index(const Index& index, const Header& header, double build_seconds, io::ByteSink& sink,
                 const std::optional<ShardInfo>& shard) {
  const ShardInfo s = shard ? *shard : whole_database(index.images());
  if (const std::string problem = s.problem(index.images().size()); !problem.empty())
    throw UsageError("cannot save the index as " + problem);
  nlohmann::json info = {{"method", index.method()},
                         {"params", index.params()},
                         {"layout", to_json(header)},
                         {"images", index.images().size()},
                         {"descriptors", index.descriptors()},
                         {"build_seconds", build_seconds},
                         {"shard", s.to_json()}};
  const std::string text = info.dump();
  if (text.size() > kMaxHeaderBytes) throw UsageError("index header is larger than 64 MiB (too much provenance)");

  PayloadWriter out(sink);
  out.write(kMagic.data(), kMagic.size());
  out.put(kIndexVersion.major);
  out.put(kIndexVersion.minor);
  out.put(static_cast<std::uint32_t>(text.size()));
  out.write(text.data(), text.size());
  for (const ImageInfo& image : index.images()) {
    out.put(image.id);
    out.put(image.width);
    out.put(image.height);
    out.put(image.descriptors);
    out.put(static_cast<std::uint32_t>(image.name.size()));
    out.write(image.name.data(), image.name.size());
  }
  const std::uint64_t before = out.written();
  index.save_payload(out);
  const std::uint64_t payload = out.written() - before;
  const std::uint32_t crc = out.crc();
  sink.write(kEndTag.data(), kEndTag.size());
  sink.write(&payload, sizeof payload);
  sink.write(&crc, sizeof crc);
}

LoadedIndex load_index(const std::string& path) {
  io::ByteSource source(path);
  return load_index(source);
}

LoadedIndex load_index(io::ByteSource& source) {
  PayloadReader in(source);
  if (!io::is_std_stream(source.path())) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(source.path(), ec)) {
      const auto size = std::filesystem::file_size(source.path(), ec);
      if (!ec) in.set_input_size(size);
    }
  }
  const std::string& name = source.name();

  std::array<std::uint8_t, 8> magic{};
  in.read(magic.data(), magic.size(), "magic");
  if (!is_index_file(magic)) throw FormatError(name + ": not an index file (wrong magic bytes)");
  LoadedIndex loaded;
  loaded.version.major = in.get<std::uint16_t>("version");
  loaded.version.minor = in.get<std::uint16_t>("version");
  if (loaded.version.major > kIndexVersion.major)
    throw VersionError(name + ": index format version " + loaded.version.str() + " is newer than this program reads (" +
                       kIndexVersion.str() + "); upgrade vpr-cues");
  if (loaded.version.major < 1)
    throw FormatError(name + ": index format version " + loaded.version.str() + " does not exist");
  in.set_minor_version(loaded.version.minor);
  const auto length = in.get<std::uint32_t>("header length");
  if (length > kMaxHeaderBytes) in.fail("header length " + std::to_string(length) + " exceeds 64 MiB");
  const std::string text = in.get_string(length, "header");

  const Method* method = nullptr;
  std::uint64_t images = 0, descriptors = 0;
  bool has_shard = false;
  try {
    loaded.info = json_fields::parse(text, name + ": header", json_fields::kMaxDepth + 1);  // `layout`: a set header
    if (!loaded.info.is_object()) in.fail("header is not a JSON object");
    method = &search::method(loaded.info.at("method").get<std::string>());
    loaded.header = header_from_json(loaded.info.at("layout"), name);
    validate(loaded.header, name);
    for (const char* key : {"images", "descriptors"})
      if (!loaded.info.at(key).is_number_unsigned())
        in.fail(std::string("header: ") + key + " is not an unsigned integer");
    if (loaded.info.contains("build_seconds") && !loaded.info["build_seconds"].is_number())
      in.fail("header: build_seconds is not a number");
    images = loaded.info.at("images").get<std::uint64_t>();
    descriptors = loaded.info.at("descriptors").get<std::uint64_t>();
    if (loaded.info.contains("shard")) {
      has_shard = true;
      try {
        loaded.shard = ShardInfo::from_json(loaded.info["shard"], "header", images);
      } catch (const FormatError& e) {
        in.fail(e.what());
      }
    }
  } catch (const nlohmann::json::exception& e) {
    in.fail(std::string("header: ") + e.what());
  } catch (const UsageError& e) {
    in.fail(std::string("header: ") + e.what());
  }
  if (images > std::numeric_limits<std::uint32_t>::max()) in.fail("header: image count out of range");
  const nlohmann::json params = check_params(*method, loaded.info.value("params", nlohmann::json::object()), name);
  try {
    loaded.index = method->create(params, loaded.header);
  } catch (const UsageError& e) {  // parameters the table accepts but the layout does not (lsh's key, mih's substrings)
    in.fail(std::string("header: ") + e.what());
  }

  std::vector<ImageInfo> table;
  std::uint64_t counted = 0;
  for (std::uint64_t i = 0; i < images; ++i) {
    const std::string where = "image table entry " + std::to_string(i);
    ImageInfo image;
    image.id = in.get<std::uint64_t>(where);
    image.width = in.get<std::uint32_t>(where);
    image.height = in.get<std::uint32_t>(where);
    image.descriptors = in.get<std::uint32_t>(where);
    const auto name_length = in.get<std::uint32_t>(where);
    if (name_length > kMaxNameLength)
      in.fail(where + ": name length " + std::to_string(name_length) + " exceeds 64 KiB");
    image.name = in.get_string(name_length, where);
    if (const std::string problem = name_problem(image.name); !problem.empty())
      in.fail(where + ": image name '" + printable(image.name) + "' " + problem);
    counted += image.descriptors;
    table.push_back(std::move(image));
  }
  if (counted != descriptors)
    in.fail("image table holds " + std::to_string(counted) + " descriptors, header says " +
            std::to_string(descriptors));
  const ShardInfo whole = whole_database(table);
  if (!has_shard) loaded.shard = whole;
  if (loaded.shard.count == 1 && loaded.shard.digest != whole.digest)
    in.fail("header: shard.digest " + loaded.shard.digest + " is not the digest of the image table (" + whole.digest +
            ")");
  loaded.index->restore_images(std::move(table));

  const std::uint64_t before = in.consumed();
  try {
    loaded.index->load_payload(in);
  } catch (const TruncatedError&) {
    throw;
  } catch (const FormatError& e) {
    // The checksum comes after the payload, so a structural error is found first: it means a damaged
    // file or one that another writer got wrong.
    throw FormatError(std::string(e.what()) + " (the index file is corrupt or was not written by a conforming writer)");
  }
  const std::uint64_t payload = in.consumed() - before;
  const std::uint32_t crc = in.crc();

  std::array<char, 4> tag{};
  source.read_exact(tag.data(), tag.size(), "end record");
  if (tag != kEndTag) in.fail("payload of method " + method->name + " does not end where the end record should start");
  std::uint64_t recorded = 0;
  std::uint32_t recorded_crc = 0;
  source.read_exact(&recorded, sizeof recorded, "end record");
  source.read_exact(&recorded_crc, sizeof recorded_crc, "end record");
  if (recorded != payload)
    in.fail("payload is " + std::to_string(payload) + " bytes, the end record says " + std::to_string(recorded));
  if (recorded_crc != crc) in.fail("checksum mismatch (the file is corrupt)");
  if (!source.peek(1).empty()) in.fail("unexpected bytes after the end record");
  return loaded;
}

nlohmann::json index_summary(const search::LoadedIndex& loaded, const std::string& name) {
  const search::Index& index = *loaded.index;
  const std::uint64_t n = index.descriptors();
  nlohmann::json j = {
      {"file", name},
      {"kind", "index"},
      {"version", loaded.version.str()},
      {"method", index.method()},
      {"spec", index.spec()},
      {"params", index.params()},
      {"layout", index.layout().layout_string()},
      {"augmented_bits", index.layout().augmented_bits()},
      {"images", index.images().size()},
      {"descriptors", n},
      {"memory_bytes", index.memory_bytes()},
      {"bytes_per_descriptor", n > 0 ? static_cast<double>(index.memory_bytes()) / static_cast<double>(n) : 0.0},
      {"stats", index.stats()}};
  if (loaded.info.contains("build_seconds")) j["build_seconds"] = loaded.info["build_seconds"];
  j["shard"] = loaded.shard.to_json();
  return j;
}

}  // namespace vpr::search

#include <catch2/catch.hpp>

#include <cstring>

#include <zlib.h>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "../memory_probe.hpp"
#include "testdata.hpp"

using namespace vpr;

namespace {

test::SetShape full_shape(std::uint32_t base_bits) {
  test::SetShape s;
  s.base_bits = base_bits;
  s.kc_bits = 16;
  s.kc_weight = 3;
  s.weighted_bits = 12;
  s.cue_value_channels = 2;
  s.images = 4;
  s.max_keypoints = 9;
  return s;
}

void put_u64(std::string& s, std::size_t at, std::uint64_t v) { std::memcpy(s.data() + at, &v, 8); }

}  // namespace

TEST_CASE("stream round trips for every width", "[stream]") {
  test::TempDir dir;
  for (std::uint32_t bits : {1u, 64u, 128u, 256u, 486u, 512u}) {
    for (bool cues : {false, true}) {
      test::SetShape shape = cues ? full_shape(bits) : test::SetShape{};
      shape.base_bits = bits;
      const auto set = test::random_set(shape);
      const std::string path = dir.file("s.vprs");
      io::write_set(path, io::Encoding::stream, set);
      CHECK(io::read_set(path) == set);
    }
  }
}

TEST_CASE("an empty set and records without keypoints round trip", "[stream]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.images = 0;
  auto empty = test::random_set(shape);
  io::write_set(dir.file("e"), io::Encoding::stream, empty);
  CHECK(io::read_set(dir.file("e")) == empty);

  shape.images = 3;
  shape.max_keypoints = 0;
  auto none = test::random_set(shape);
  io::write_set(dir.file("n"), io::Encoding::stream, none);
  CHECK(io::read_set(dir.file("n")) == none);
}

TEST_CASE("every prefix of a stream is read completely or rejected as truncated", "[stream]") {
  test::TempDir dir;
  auto shape = full_shape(100);
  shape.images = 3;
  shape.max_keypoints = 4;
  const auto set = test::random_set(shape);
  const std::string path = dir.file("full.vprs");
  io::write_set(path, io::Encoding::stream, set);
  const std::string bytes = test::read_file(path);
  const std::string cut = dir.file("cut.vprs");
  for (std::size_t len = 0; len < bytes.size(); ++len) {
    test::write_file(cut, bytes.substr(0, len));
    INFO("prefix of " << len << " of " << bytes.size() << " bytes");
    CHECK_THROWS_AS(io::read_set(cut), TruncatedError);
  }
  test::write_file(cut, bytes);
  CHECK(io::read_set(cut) == set);
}

TEST_CASE("corrupt streams are rejected with a clear error", "[stream]") {
  test::TempDir dir;
  const auto set = test::random_set(full_shape(256));
  const std::string path = dir.file("s.vprs");
  io::write_set(path, io::Encoding::stream, set);
  const std::string good = test::read_file(path);
  const std::string bad = dir.file("bad.vprs");
  std::uint32_t header_len = 0;
  std::memcpy(&header_len, good.data() + 12, 4);
  const std::size_t first_record = 16 + header_len;

  SECTION("newer major version names both versions") {
    std::string b = good;
    b[8] = 2;
    test::write_file(bad, b);
    CHECK_THROWS_AS(io::read_set(bad), VersionError);
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("version 2.1") && Catch::Contains("reads (1.1)"));
  }
  SECTION("a flipped descriptor byte fails the checksum") {
    std::string b = good;
    b[b.size() - 40] ^= 0x01;
    test::write_file(bad, b);
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("checksum"));
  }
  SECTION("trailing data after the end record") {
    test::write_file(bad, good + "x");
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("after the end record"));
  }
  SECTION("unknown tag of the same minor version") {
    std::string b = good;
    b[first_record] = 'X';
    test::write_file(bad, b);
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("unknown record tag"));
  }
  SECTION("a declared payload length far beyond the input is truncation, not an allocation") {
    std::string b = good.substr(0, first_record + 12);
    put_u64(b, first_record + 4, std::uint64_t{1} << 60);
    test::write_file(bad, b);
    CHECK_THROWS_AS(io::read_set(bad), TruncatedError);
  }
  SECTION("a keypoint count that disagrees with the record length") {
    std::string b = good;
    // id (8) + name length (4) + name + width + height, then the keypoint count.
    std::uint32_t name_len = 0;
    std::memcpy(&name_len, b.data() + first_record + 12 + 8, 4);
    const std::size_t count_at = first_record + 12 + 8 + 4 + name_len + 8;
    b[count_at] = static_cast<char>(b[count_at] + 1);
    test::write_file(bad, b);
    CHECK_THROWS_WITH(io::read_set(bad), Catch::Contains("record 0") && Catch::Contains("keypoints need"));
  }
  SECTION("bad magic") {
    std::string b = good;
    b[3] = 'X';
    test::write_file(bad, b);
    CHECK_THROWS_AS(io::read_set(bad), FormatError);
  }
}

TEST_CASE("records with unknown tags of a newer minor version are skipped", "[stream]") {
  test::TempDir dir;
  const auto set = test::random_set(full_shape(64));
  const std::string path = dir.file("s.vprs");
  io::write_set(path, io::Encoding::stream, set);
  std::string b = test::read_file(path);
  std::uint32_t header_len = 0;
  std::memcpy(&header_len, b.data() + 12, 4);
  const std::size_t first_record = 16 + header_len;
  // A future record "NEW?" with 5 payload bytes before the first image, in a file of minor version 2.
  std::string extra = "NEW?" + std::string(8, '\0') + "abcde";
  put_u64(extra, 4, 5);
  b.insert(first_record, extra);
  b[10] = 2;
  const std::size_t end_at = b.size() - 24;  // the end record: tag, length, count, CRC
  const auto crc =
      static_cast<std::uint32_t>(::crc32(0, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(end_at)));
  std::memcpy(b.data() + b.size() - 4, &crc, 4);
  const std::string future = dir.file("future.vprs");
  test::write_file(future, b);
  CHECK(io::open_reader(future)->version() == FormatVersion{1, 2});
  CHECK(io::read_set(future) == set);

  b[10] = 1;  // the same bytes claiming minor 1 (this reader's): the tag is unknown to its own version
  test::write_file(future, b);
  CHECK_THROWS_WITH(io::read_set(future), Catch::Contains("unknown record tag 'NEW?'"));
}

// formats/descriptor-set.md sec. 4: declared lengths never allocate more than the input holds.
TEST_CASE("a tiny stream declaring a huge header or record fails as truncated in bounded memory", "[stream][limits]") {
  test::TempDir dir;
  const auto set = test::random_set(test::SetShape{});
  const std::string good = dir.file("good.vprs");
  io::write_set(good, io::Encoding::stream, set);
  const std::string bytes = test::read_file(good);
  std::uint32_t header_len = 0;
  std::memcpy(&header_len, bytes.data() + 12, 4);
  const std::size_t first_record = 16 + header_len;
  const auto expect_truncated = [&](const std::string& stream, const std::string& inside) {
    const std::string path = dir.file("huge.vprs");
    test::write_file(path, stream);
    const auto probe = test::probe_memory([&] { io::read_set(path); });
    CHECK(probe.outcome == test::MemoryProbe::Outcome::vpr_error);
    CHECK_THAT(probe.message, Catch::Contains("truncated: input ends inside " + inside));
    if (test::kMemoryMeasurable) CHECK(probe.peak_growth < (8U << 20));
  };

  SECTION("a header of 64 MiB - 1 bytes in a 40-byte file") {
    std::string s = bytes.substr(0, 40);
    const std::uint32_t huge = (64U << 20) - 1;
    std::memcpy(s.data() + 12, &huge, 4);
    expect_truncated(s, "the header");
  }
  SECTION("a record of 2^62 bytes") {
    std::string s = bytes.substr(0, first_record + 40);
    put_u64(s, first_record + 4, std::uint64_t{1} << 62);
    expect_truncated(s, "record 0");
  }
}

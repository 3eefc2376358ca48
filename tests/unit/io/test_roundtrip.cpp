#include <catch2/catch.hpp>

#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "testdata.hpp"

using namespace vpr;
using io::Encoding;

TEST_CASE("conversions between the three encodings are lossless", "[roundtrip]") {
  test::TempDir dir;
  test::SetShape shape;
  shape.base_bits = 486;
  shape.kc_bits = 16;
  shape.kc_weight = 16;
  shape.weighted_bits = 12;
  shape.cue_value_channels = 2;
  shape.images = 5;
  const auto set = test::random_set(shape);

  // core -> h5 -> stream -> text -> h5 -> core, with names that do not match the encodings: readers
  // detect by magic bytes.
  io::write_set(dir.file("a.bin"), Encoding::hdf5, set);
  const auto a = io::read_set(dir.file("a.bin"));
  CHECK(a == set);
  io::write_set(dir.file("b.h5"), Encoding::stream, a);
  const auto b = io::read_set(dir.file("b.h5"));
  CHECK(b == set);
  io::write_set(dir.file("c.vprs"), Encoding::text, b);
  const auto c = io::read_set(dir.file("c.vprs"));
  CHECK(c == set);
  io::write_set(dir.file("d.jsonl"), Encoding::hdf5, c);
  CHECK(io::read_set(dir.file("d.jsonl")) == set);

  // The same set gives byte-identical files in each encoding.
  io::write_set(dir.file("s2"), Encoding::stream, c);
  CHECK(test::read_file(dir.file("b.h5")) == test::read_file(dir.file("s2")));
  io::write_set(dir.file("t2"), Encoding::text, a);
  CHECK(test::read_file(dir.file("c.vprs")) == test::read_file(dir.file("t2")));
  io::write_set(dir.file("h2"), Encoding::hdf5, b);  // no time stamps inside: reruns are identical
  CHECK(test::read_file(dir.file("a.bin")) == test::read_file(dir.file("h2")));
}

TEST_CASE("encoding names and detection", "[roundtrip]") {
  CHECK(io::encoding_for_path("x.h5") == Encoding::hdf5);
  CHECK(io::encoding_for_path("X.HDF5") == Encoding::hdf5);
  CHECK(io::encoding_for_path("x.jsonl") == Encoding::text);
  CHECK(io::encoding_for_path("x.vprs") == Encoding::stream);
  CHECK(io::encoding_for_path("-") == Encoding::stream);
  CHECK(io::parse_encoding("h5") == Encoding::hdf5);
  CHECK_THROWS_AS(io::parse_encoding("xml"), UsageError);
  const std::string junk = "GIF89a..";
  CHECK_FALSE(io::detect_encoding({reinterpret_cast<const std::uint8_t*>(junk.data()), junk.size()}));
  const std::string text = "\n  {\"vpr\":1}";
  CHECK(io::detect_encoding({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}) == Encoding::text);
}

TEST_CASE("a reader refuses what is not a descriptor set", "[roundtrip]") {
  test::TempDir dir;
  test::write_file(dir.file("empty"), "");
  CHECK_THROWS_WITH(io::read_set(dir.file("empty")), Catch::Contains("truncated") && Catch::Contains("empty"));
  test::write_file(dir.file("gif"), "GIF89a\x01\x02");
  CHECK_THROWS_WITH(io::read_set(dir.file("gif")),
                    Catch::Contains("not a descriptor set") && Catch::Contains("47 49 46"));
  CHECK_THROWS_AS(io::read_set(dir.file("missing")), IoError);
}

TEST_CASE("a writer that is not finished leaves no file, in every encoding", "[roundtrip]") {
  test::TempDir dir;
  const auto set = test::random_set({});
  for (Encoding e : {Encoding::stream, Encoding::hdf5, Encoding::text}) {
    const std::string path = dir.file("out." + io::to_string(e));
    {
      auto w = io::open_writer(path, e, set.header);
      w->write(set.images[0]);
    }
    CHECK_FALSE(std::filesystem::exists(path));
  }
  CHECK(std::filesystem::is_empty(dir.path()));
}

TEST_CASE("writers validate records against the header", "[roundtrip]") {
  test::TempDir dir;
  auto set = test::random_set({});
  set.images[0].keypoints.pop_back();
  for (Encoding e : {Encoding::stream, Encoding::hdf5, Encoding::text}) {
    auto w = io::open_writer(dir.file("x"), e, set.header);
    CHECK_THROWS_WITH(w->write(set.images[0]), Catch::Contains("record 0") && Catch::Contains("descriptors"));
  }
}

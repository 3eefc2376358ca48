// vpr-extract's work on a list (features/extract_images.hpp): the readable images found in one
// decoding pass, and their records in input order with their input positions as ids, alike on any
// number of threads.
#include <catch2/catch.hpp>

#include <vpr/core/error.hpp>
#include <vpr/features/extract_images.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "testdata.hpp"

using namespace vpr;

TEST_CASE("extract images: unreadable ones are found, the rest keep their input positions as ids",
          "[features][extract]") {
  test::TempDir dir;
  const std::string corridor = std::string(VPR_SOURCE_DIR) + "/tests/data/corridor/query/";
  test::write_file(dir.file("bad.jpg"), "not an image");
  const std::vector<features::ImageEntry> entries = {{"q/0.jpg", corridor + "0000000.jpg"},
                                                     {"q/bad.jpg", dir.file("bad.jpg")},
                                                     {"q/1.jpg", corridor + "0000001.jpg"},
                                                     {"q/missing.jpg", dir.file("missing.jpg")}};  // name, path
  std::uint64_t seen = 0;
  const features::Readable readable =
      features::find_readable(entries, {}, 2, [&](std::uint64_t done, auto) { seen = done; });
  CHECK(seen == 4);
  CHECK(readable.positions == std::vector<std::size_t>{0, 2});
  REQUIRE(readable.unreadable.size() == 2);
  CHECK(readable.unreadable[0].name == "q/bad.jpg");
  CHECK_THAT(readable.unreadable[0].error, Catch::Contains(dir.file("bad.jpg")));
  CHECK(readable.unreadable[1].name == "q/missing.jpg");

  features::ExtractorOptions options;
  options.max_features = 300;
  const features::Extractor extractor(options);
  std::vector<DescriptorSet> runs;
  for (unsigned threads : {1U, 2U}) {
    const std::string out = dir.file("t" + std::to_string(threads) + ".vprs");
    auto writer = io::open_writer(out, io::Encoding::stream, extractor.header());
    const auto stats = features::extract_images(entries, readable.positions, {}, extractor, *writer, threads);
    writer->finish();
    CHECK(stats.images == 2);
    runs.push_back(io::read_set(out));
    CHECK(stats.descriptors == runs.back().images[0].size() + runs.back().images[1].size());
    CHECK(stats.fewest == std::min(runs.back().images[0].size(), runs.back().images[1].size()));
  }
  REQUIRE(runs[0].images.size() == 2);
  CHECK(runs[0].images[0].id == 0);
  CHECK(runs[0].images[0].name == "q/0.jpg");
  CHECK(runs[0].images[1].id == 2);
  CHECK(runs[0].images[1].name == "q/1.jpg");
  ImageRecord direct = extractor.extract(features::load_gray(corridor + "0000001.jpg"));
  direct.id = 2;
  direct.name = "q/1.jpg";
  CHECK(runs[0].images[1] == direct);
  CHECK(runs[1].images == runs[0].images);
  // Bad input fails with the file named.
  auto writer = io::open_writer(dir.file("x.vprs"), io::Encoding::stream, extractor.header());
  CHECK_THROWS_WITH(features::extract_images(entries, {1}, {}, extractor, *writer, 1),
                    Catch::Contains(dir.file("bad.jpg")));
}

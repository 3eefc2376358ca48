// vpr::image, the one image decoder: header sizes, the pixel cap, the bounded read, the damage checks
// (truncated and corrupted PNG and JPEG), exact 8/16-bit maps, and the first decode from many threads.
#include <catch2/catch.hpp>

#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include <vpr/core/error.hpp>
#include <vpr/image/image.hpp>
#include <vpr/image/mat.hpp>

namespace vi = vpr::image;
using Bytes = std::vector<std::uint8_t>;

namespace {

const std::string kData = std::string(VPR_SOURCE_DIR) + "/tests/data/";
const std::string kJpeg = kData + "corridor/query/0000000.jpg";

Bytes read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return Bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void put32(Bytes& b, std::uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<std::uint8_t>(v >> s));
}
void chunk(Bytes& png, const char* type, const Bytes& data) {
  put32(png, static_cast<std::uint32_t>(data.size()));
  const std::size_t start = png.size();
  png.insert(png.end(), type, type + 4);
  png.insert(png.end(), data.begin(), data.end());
  put32(png, static_cast<std::uint32_t>(crc32(0, png.data() + start, static_cast<uInt>(png.size() - start))));
}
// A PNG whose IHDR says width x height, 8-bit gray, with `idat` as its only IDAT.
Bytes png_with_header(std::uint32_t width, std::uint32_t height, const Bytes& idat) {
  Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  Bytes ihdr;
  put32(ihdr, width);
  put32(ihdr, height);
  ihdr.insert(ihdr.end(), {8, 0, 0, 0, 0});
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", idat);
  chunk(png, "IEND", {});
  return png;
}

struct TempDir {
  std::filesystem::path path;
  TempDir() : path(std::filesystem::temp_directory_path() / ("vpr_test_image_" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
  std::string write(const std::string& name, const Bytes& b) const {
    const std::string p = (path / name).string();
    std::ofstream(p, std::ios::binary)
        .write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    return p;
  }
};

template <class F>
std::string message_of(F&& f) {
  try {
    f();
  } catch (const vpr::Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

// First, before any other case has built the codec table: many threads make their first decode at
// once (under ThreadSanitizer this is the case the guard is for).
TEST_CASE("image: the first decodes of many threads at once agree", "[image]") {
  const Bytes jpeg = read_all(kJpeg);
  std::vector<cv::Mat> out(6);
  std::vector<std::thread> threads;
  for (std::size_t i = 0; i < out.size(); ++i)
    threads.emplace_back([&, i] { out[i] = vi::decode_mat(jpeg, vi::Mode::gray, "corridor.jpg"); });
  for (auto& t : threads) t.join();
  for (const auto& m : out) {
    REQUIRE(m.type() == CV_8UC1);
    CHECK(cv::norm(m, out[0], cv::NORM_INF) == 0);
  }
}

TEST_CASE("image: header sizes of every format with a parser", "[image]") {
  const Bytes jpeg = read_all(kJpeg);
  const auto j = vi::read_header(jpeg, "a.jpg");
  REQUIRE(j);
  const cv::Mat decoded = vi::decode_mat(jpeg, vi::Mode::gray, "a.jpg");
  CHECK(j->format == vi::Format::jpeg);
  CHECK(j->width == static_cast<std::uint64_t>(decoded.cols));
  CHECK(j->height == static_cast<std::uint64_t>(decoded.rows));

  const auto p = vi::read_header(png_with_header(20000, 30000, {}), "b.png");
  REQUIRE(p);
  CHECK((p->format == vi::Format::png && p->width == 20000 && p->height == 30000));

  const std::string pgm_text = "P5\n# a comment\n3 2\n255\n";
  Bytes pgm(pgm_text.begin(), pgm_text.end());
  pgm.insert(pgm.end(), {1, 2, 3, 4, 5, 6});
  const auto n = vi::read_header(pgm, "c.pgm");
  REQUIRE(n);
  CHECK((n->format == vi::Format::pnm && n->width == 3 && n->height == 2));
  const cv::Mat g = vi::decode_mat(pgm, vi::Mode::unchanged, "c.pgm");
  REQUIRE((g.rows == 2 && g.cols == 3));
  CHECK((g.at<std::uint8_t>(0, 0) == 1 && g.at<std::uint8_t>(1, 2) == 6));
  // Cut the pixels short: damaged, not decoded as a partial image.
  pgm.pop_back();
  CHECK_THROWS_AS(vi::decode_mat(pgm, vi::Mode::gray, "c.pgm"), vpr::TruncatedError);
  // ASCII: numbers between white space and comments, all of them (OpenCV's decoder would print its
  // own message on stderr before failing).
  const auto ascii = [](const std::string& text) { return Bytes(text.begin(), text.end()); };
  const cv::Mat a = vi::decode_mat(ascii("P2 3 2 255\n0 1 2 # row\n3 4 9\n"), vi::Mode::unchanged, "d.pgm");
  REQUIRE((a.rows == 2 && a.cols == 3));
  CHECK((a.at<std::uint8_t>(0, 1) == 1 && a.at<std::uint8_t>(1, 2) == 9));
  // The one separator after maxval is the decoder's; a comment there is read as pixel values.
  CHECK(message_of([&] { vi::check(ascii("P2 3 2 9# max\n0 1 2 3 4 9\n"), "d.pgm", {}); }) ==
        "d.pgm: damaged PNM image: byte 109 at offset 10 among the pixel values (digits expected)");
  CHECK(message_of([&] { vi::check(ascii("P2 3 2 9 0 1 2 3 4 9"), "d.pgm", {}); }) ==
        "d.pgm: damaged PNM image: truncated: the last pixel value runs into the end of the file");
  CHECK(message_of([&] { vi::check(ascii("P2 3 2 9\n0 1 2 3 x 5\n"), "e.pgm", {}); }) ==
        "e.pgm: damaged PNM image: byte 120 at offset 17 among the pixel values (digits expected)");
  CHECK(message_of([&] { vi::check(ascii("P3 2 1 255\n1 2 3 4 5\n"), "f.ppm", {}); }) ==
        "f.ppm: damaged PNM image: truncated: the pixel values end after 5 of 6");
  CHECK(vi::decode_mat(ascii("P1 4 1 0101"), vi::Mode::unchanged, "g.pbm").cols == 4);
  // The byte after a number ends it, even a '#' ("1# 2" is width 1, height 2, as for
  // OpenCV's decoder).
  const auto sizes = vi::read_header(ascii("P2\n1# 2\n3 4 9\n"), "h.pgm");
  REQUIRE(sizes);
  CHECK((sizes->width == 1 && sizes->height == 2));
  CHECK(vi::decode_mat(ascii("P2\n1# 2\n3 4 9\n"), vi::Mode::unchanged, "h.pgm").rows == 2);
  CHECK(message_of([&] { vi::check(ascii("P5 65535#65535\n1\n255\n"), "big.pgm", {}); }) ==
        "big.pgm: 65535 x 65535 pixels (4294836225) is more than the cap of 100000000 pixels (--max-pixels)");
  CHECK(message_of([&] { vi::check(ascii("P2 3 1 9\n0 1# x\n2\n"), "i.pgm", {}); }) ==
        "i.pgm: damaged PNM image: byte 120 at offset 14 among the pixel values (digits expected)");

  // BMP (BITMAPINFOHEADER, bottom-up), TIFF (little- and big-endian), WebP (VP8L, VP8X).
  Bytes bmp(54, 0);
  bmp[0] = 'B';
  bmp[1] = 'M';
  bmp[14] = 40;
  bmp[18] = 0x20;  // width 800
  bmp[19] = 0x03;
  bmp[22] = 0x58;  // height 600
  bmp[23] = 0x02;
  const auto b = vi::read_header(bmp, "d.bmp");
  REQUIRE(b);
  CHECK((b->format == vi::Format::bmp && b->width == 800 && b->height == 600));

  const Bytes tiff_le = {'I', 'I', 42, 0, 8, 0, 0, 0, 2,    0,                        // header, IFD with 2 entries
                         0,   1,   3,  0, 1, 0, 0, 0, 0x40, 0x01, 0, 0,               // ImageWidth SHORT 320
                         1,   1,   4,  0, 1, 0, 0, 0, 0xF0, 0,    0, 0, 0, 0, 0, 0};  // ImageLength LONG 240
  const auto t = vi::read_header(tiff_le, "e.tif");
  REQUIRE(t);
  CHECK((t->format == vi::Format::tiff && t->width == 320 && t->height == 240));
  const Bytes tiff_be = {'M', 'M', 0, 42, 0,    0,    0, 8, 0,    2,    1, 0, 0, 4, 0, 0,
                         0,   1,   0, 0,  0x4E, 0x20,                                       // ImageWidth LONG 20000
                         1,   1,   0, 3,  0,    0,    0, 1, 0x4E, 0x20, 0, 0, 0, 0, 0, 0};  // ImageLength SHORT 20000
  const auto tb = vi::read_header(tiff_be, "f.tif");
  REQUIRE(tb);
  CHECK((tb->width == 20000 && tb->height == 20000));
  // Sizes the decoder would read otherwise are damage, not a size (tests/fuzz/README.md, finding 9:
  // libtiff keeps the first of two ImageWidth entries; the cap was checked on the second).
  Bytes twice = tiff_le;
  twice[8] = 3;
  twice.insert(twice.begin() + 34, {0, 1, 3, 0, 1, 0, 0, 0, 1, 0, 0, 0});  // a second ImageWidth, 1
  CHECK(message_of([&] { vi::read_header(twice, "h.tif"); }) == "h.tif: damaged TIFF image: the first IFD has ImageWidth twice");
  Bytes counted = tiff_le;
  counted[14] = 2;  // ImageWidth with 2 values
  CHECK(message_of([&] { vi::read_header(counted, "i.tif"); }) ==
        "i.tif: damaged TIFF image: ImageWidth has 2 values (1 expected)");
  // The decoder buffers a strip of RowsPerStrip rows (a file of 4 x 3 pixels, RowsPerStrip 12090,
  // width 23812: 1.15 GB asked of the allocator): the strip is held to the pixel cap as well.
  Bytes strip = tiff_le;
  strip[8] = 3;
  strip.insert(strip.begin() + 34, {0x16, 1, 4, 0, 1, 0, 0, 0, 0x3A, 0x2F, 0, 0});  // RowsPerStrip LONG 12090
  CHECK(vi::read_header(strip, "j.tif")->block_pixels == 320ULL * 12090);
  vi::Limits small;
  small.max_pixels = 1000000;
  CHECK(message_of([&] { vi::check(strip, "j.tif", small); }) ==
        "j.tif: a TIFF strip or tile of 3868800 pixels (RowsPerStrip or TileWidth x TileLength) is more than the cap "
        "of 1000000 pixels (--max-pixels): the decoder buffers one whole");
  strip[42] = strip[43] = strip[44] = strip[45] = 0xFF;  // 2^32 - 1: one strip, the image's height
  CHECK(vi::read_header(strip, "k.tif")->block_pixels == 320ULL * 240);

  Bytes webp = {'R', 'I', 'F', 'F', 22, 0, 0, 0, 'W', 'E', 'B', 'P', 'V', 'P', '8', 'L', 10, 0, 0, 0, 0x2F};
  const std::uint32_t bits = (640 - 1) | (480 - 1) << 14;
  for (int s = 0; s < 32; s += 8) webp.push_back(static_cast<std::uint8_t>(bits >> s));
  webp.resize(32, 0);
  const auto w = vi::read_header(webp, "g.webp");
  REQUIRE(w);
  CHECK((w->format == vi::Format::webp && w->width == 640 && w->height == 480));
  // Recognised only as OpenCV's decoders recognise them: a WebP of fewer than 32
  // bytes is cut; "P4" followed by no white space is no PNM (OpenCV hands it to other decoders).
  webp.resize(31);
  CHECK_THROWS_AS(vi::read_header(webp, "g.webp"), vpr::TruncatedError);
  const std::string p44 = "P44 \n4 255\n";
  CHECK_FALSE(vi::read_header(Bytes(p44.begin(), p44.end()), "p44"));

  const Bytes text = {'h', 'e', 'l', 'l', 'o'};
  CHECK_FALSE(vi::read_header(text, "h.txt"));
}

TEST_CASE("image: the pixel cap refuses a 20000 x 20000 PNG from its header, fast", "[image]") {
  // The real thing: 400 MB of zero pixels compress to about 389 KB.
  Bytes raw(20001, 0);
  z_stream z{};
  REQUIRE(deflateInit(&z, 9) == Z_OK);
  Bytes idat(1 << 20);
  z.next_out = idat.data();
  z.avail_out = static_cast<uInt>(idat.size());
  for (int row = 0; row < 20000; ++row) {
    z.next_in = raw.data();
    z.avail_in = static_cast<uInt>(raw.size());
    REQUIRE(deflate(&z, row + 1 == 20000 ? Z_FINISH : Z_NO_FLUSH) != Z_STREAM_ERROR);
  }
  idat.resize(idat.size() - z.avail_out);
  deflateEnd(&z);
  CHECK(idat.size() < 1000000);
  const TempDir dir;
  const std::string path = dir.write("huge.png", png_with_header(20000, 20000, idat));

  const auto start = std::chrono::steady_clock::now();
  const std::string msg = message_of([&] { vi::load(path, vi::Mode::gray); });
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  CHECK(seconds < 0.5);
  CHECK(msg.find(path) != std::string::npos);
  CHECK(msg.find("20000 x 20000") != std::string::npos);
  CHECK(msg.find("100000000") != std::string::npos);
  // The cap is changeable: a smaller one refuses the corridor image, which the default takes.
  CHECK_NOTHROW(vi::load(kJpeg, vi::Mode::gray));
  CHECK_THROWS_AS(vi::load(kJpeg, vi::Mode::gray, {1000, vi::kDefaultMaxBytes}), vpr::FormatError);
}

TEST_CASE("image: bounded reads of devices and large files", "[image]") {
  const auto start = std::chrono::steady_clock::now();
  const std::string zero = message_of([] { vi::load("/dev/zero", vi::Mode::unchanged); });
  CHECK(zero.find("/dev/zero") != std::string::npos);
  CHECK(zero.find("not a readable image") != std::string::npos);
  // Without a pixel cap, formats are not sniffed: the byte cap stops it.
  const std::string capped = message_of([] { vi::load("/dev/zero", vi::Mode::unchanged, {0, 1 << 20}); });
  CHECK(capped.find("1048576 bytes") != std::string::npos);
  CHECK(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 0.5);
  // A regular file past the cap fails before it is read.
  const std::string big = message_of([] { vi::read_file(kJpeg, 1000, true); });
  CHECK(big.find("more than 1000 bytes") != std::string::npos);
  CHECK_THROWS_AS(vi::read_file(kData, 1000, true), vpr::IoError);  // a folder
  CHECK_THROWS_AS(vi::read_file(kData + "nope.png", 1000, true), vpr::IoError);
}

TEST_CASE("image: a truncated or corrupted JPEG is damaged, not a partial image", "[image]") {
  const Bytes jpeg = read_all(kJpeg);
  for (const std::size_t keep : {jpeg.size() - 2, jpeg.size() / 2, std::size_t{700}, std::size_t{3}}) {
    const Bytes cut(jpeg.begin(), jpeg.begin() + static_cast<std::ptrdiff_t>(keep));
    INFO("kept " << keep << " of " << jpeg.size() << " bytes");
    const std::string msg = message_of([&] { vi::decode_mat(cut, vi::Mode::gray, "cut.jpg"); });
    CHECK(msg.find("cut.jpg: damaged JPEG image: truncated") != std::string::npos);
  }
  // A well-formed marker structure with a bogus restart marker inside the scan: libjpeg's warning
  // ("Corrupt JPEG data") is a FormatError, and nothing is printed.
  Bytes bad = jpeg;
  const std::size_t mid = bad.size() / 2;
  bad[mid] = 0xFF;
  bad[mid + 1] = 0xD3;
  const std::string msg = message_of([&] { vi::decode_mat(bad, vi::Mode::gray, "bad.jpg"); });
  CHECK(msg.find("bad.jpg: damaged JPEG image") != std::string::npos);
}

TEST_CASE("image: a truncated or corrupted PNG is damaged", "[image]") {
  const Bytes png = read_all(kData + "opencv_graf_homography/graf1.png");
  REQUIRE(vi::decode_mat(png, vi::Mode::gray, "graf1.png").cols > 0);
  for (const std::size_t keep : {png.size() - 1, png.size() / 2, std::size_t{40}}) {
    const Bytes cut(png.begin(), png.begin() + static_cast<std::ptrdiff_t>(keep));
    INFO("kept " << keep);
    const std::string msg = message_of([&] { vi::decode_mat(cut, vi::Mode::gray, "cut.png"); });
    CHECK(msg.find("cut.png: damaged PNG image: truncated") != std::string::npos);
  }
  Bytes flipped = png;
  flipped[png.size() / 2] ^= 0x10;
  const std::string msg = message_of([&] { vi::decode_mat(flipped, vi::Mode::gray, "flip.png"); });
  CHECK(msg.find("fails its CRC") != std::string::npos);
}

TEST_CASE("image: 8-bit label maps and 16-bit depth maps decode exactly", "[image]") {
  cv::Mat l8(37, 53, CV_8UC1), d16(41, 29, CV_16UC1);
  cv::randu(l8, 0, 256);
  cv::randu(d16, 0, 65536);
  for (const cv::Mat& m : {l8, d16}) {
    const auto png = vi::encode_png(m);
    const cv::Mat back = vi::decode_mat(png, vi::Mode::unchanged, "m.png");
    REQUIRE(back.type() == m.type());
    CHECK(cv::norm(back, m, cv::NORM_INF) == 0);
    const vi::Pixels px = vi::decode(png, vi::Mode::unchanged, "m.png");
    CHECK((px.width == static_cast<std::uint32_t>(m.cols) && px.height == static_cast<std::uint32_t>(m.rows)));
    CHECK((px.channels == 1 && px.depth == m.depth()));
  }
  CHECK_THROWS_AS(vi::encode_png(cv::Mat(2, 2, CV_32FC1)), vpr::UsageError);
}

TEST_CASE("image: unknown formats are refused under a cap and tried without", "[image]") {
  const Bytes junk = {'n', 'o', 't', ' ', 'a', 'n', ' ', 'i', 'm', 'a', 'g', 'e'};
  const std::string capped = message_of([&] { vi::decode(junk, vi::Mode::gray, "j.bin"); });
  CHECK(capped.find("--max-pixels 0") != std::string::npos);
  const std::string uncapped = message_of([&] { vi::decode(junk, vi::Mode::gray, "j.bin", {0, 0}); });
  CHECK(uncapped.find("j.bin: not a readable image") != std::string::npos);
  CHECK_THROWS_AS(vi::decode(Bytes{}, vi::Mode::gray, "empty.png"), vpr::FormatError);
}

// Last (it calls OpenCV's imread directly, outside the guard): the decoder gives exactly the pixels
// cv::imread gave before it, for every image in tests/data, in gray and colour.
TEST_CASE("image: every image of tests/data decodes as cv::imread decodes it", "[image]") {
  std::size_t n = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(kData)) {
    const std::string ext = e.path().extension().string();
    if (ext != ".jpg" && ext != ".png") continue;
    const std::string path = e.path().string();
    INFO(path);
    for (const auto& [mode, flag] :
         {std::pair{vi::Mode::gray, cv::IMREAD_GRAYSCALE}, std::pair{vi::Mode::color, cv::IMREAD_COLOR}}) {
      const cv::Mat ours = vi::load_mat(path, mode), theirs = cv::imread(path, flag);
      REQUIRE(ours.type() == theirs.type());
      REQUIRE(ours.size() == theirs.size());
      CHECK(cv::norm(ours, theirs, cv::NORM_INF) == 0);
    }
    ++n;
  }
  CHECK(n >= 50);
}

// Tests of the HDF5 encoding (formats/descriptor-set-hdf5.md): round trips through files and file
// images, the in-memory writer behind "-", the atomic writer, files written by other programs, and
// every rejection the spec names. Bad files are made by editing good ones with the HDF5 C API.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <hdf5.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>
#include <vpr/io/codecs.hpp>
#include <vpr/io/descriptor_io.hpp>

#include "../memory_probe.hpp"

namespace {

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using vpr::DescriptorSet;
using vpr::Header;
using vpr::ImageRecord;
using vpr::io::Encoding;

// ---------------------------------------------------------------------------------------------
// Helpers

class ScratchDir {
 public:
  ScratchDir() {
    static std::atomic<int> counter{0};
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("vpr-test-hdf5-" + std::to_string(::getpid()) + "-" +
                                         std::to_string(counter++) + "-" + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

struct Shape {
  std::uint32_t base_bits = 256;
  std::uint32_t kc_bits = 0;                    // an append-mode cue of this many bits ...
  std::uint32_t kc_weight = 0;                  // ... repeated this many times
  std::uint32_t weighted_bits = 0;              // a weighted-mode cue stored once in the cue bits
  bool cue_values = false;                      // two cue value channels
  std::vector<std::size_t> keypoints{5, 0, 9};  // per image
  std::uint64_t seed = 1;
};

Header make_header(const Shape& s) {
  Header h;
  h.descriptor = "orb";
  h.base_bits = s.base_bits;
  h.descriptor_bits = s.base_bits + s.kc_bits * s.kc_weight;
  if (s.kc_bits > 0) {
    vpr::CueLayout kc;
    kc.name = "kc";
    kc.spec = "kc:9x9,weight=" + std::to_string(s.kc_weight);
    kc.bits = s.kc_bits;
    kc.weight = s.kc_weight;
    kc.mode = "append";
    kc.offset = s.base_bits;
    kc.params = {{"u", 9}, {"v", 9}};
    h.cues.push_back(kc);
  }
  if (s.weighted_bits > 0) {
    vpr::CueLayout label;
    label.name = "label";
    label.spec = "label:20,weight=8,mode=weighted";
    label.bits = s.weighted_bits;
    label.weight = 8;
    label.mode = "weighted";
    label.offset = 0;
    h.cues.push_back(label);
    h.cue_bits = s.weighted_bits;
  }
  if (s.cue_values) h.cue_values = {"label", "depth"};
  h.extractor = {{"descriptor", "orb"}, {"max_features", 1000}};
  vpr::ProvenanceEntry extract;
  extract.program = "vpr-extract";
  extract.version = "0.1.0";
  extract.argv = {"vpr-extract", "--list", "db.txt", "-o", "db.h5"};
  extract.time = "2026-12-13T09:30:00Z";
  h.history.push_back(extract);
  vpr::ProvenanceEntry augment;
  augment.program = "vpr-augment";
  augment.version = "0.1.0";
  augment.argv = {"vpr-augment", "--cue", "kc:9x9", "--weight", "16", "db.h5"};
  augment.time = "2026-12-13T09:31:00Z";
  augment.details = {{"skipped", nlohmann::json::array()}, {"note", "schön"}};
  h.history.push_back(augment);
  vpr::validate(h, "test header");
  return h;
}

void randomize(vpr::BitMatrix& m, std::mt19937_64& rng) {
  const std::size_t rem = m.bits() % 64;
  for (std::size_t r = 0; r < m.rows(); ++r) {
    for (std::size_t w = 0; w < m.stride_words(); ++w) m.row(r)[w] = rng();
    if (rem != 0) m.row(r)[m.stride_words() - 1] &= (std::uint64_t{1} << rem) - 1;
  }
}

DescriptorSet make_set(const Shape& s) {
  DescriptorSet set;
  set.header = make_header(s);
  std::mt19937_64 rng(s.seed);
  std::uniform_real_distribution<float> coord(0.0F, 640.0F), unit(0.0F, 1.0F), angle(0.0F, 360.0F);
  std::uniform_int_distribution<int> octave(-1, 7);
  for (std::size_t i = 0; i < s.keypoints.size(); ++i) {
    ImageRecord r = ImageRecord::empty_for(set.header);
    r.id = 10 * i + 3;
    r.name = i == 1 ? "bilder/straße-ü.png" : "img/" + std::to_string(1000 + i) + ".png";
    r.width = 640;
    r.height = 480 + static_cast<std::uint32_t>(i);
    const std::size_t n = s.keypoints[i];
    for (std::size_t k = 0; k < n; ++k) {
      vpr::Keypoint kp;
      kp.x = coord(rng);
      kp.y = coord(rng);
      kp.size = 31.0F * unit(rng);
      kp.angle = k % 3 == 0 ? -1.0F : angle(rng);
      kp.response = unit(rng) * 1e-3F;
      kp.octave = octave(rng);
      r.keypoints.push_back(kp);
    }
    r.descriptors.resize(n);
    randomize(r.descriptors, rng);
    for (std::size_t k = 0; k < n * set.header.cue_values.size(); ++k) r.cue_values.push_back(unit(rng) * 12.0F);
    if (set.header.cue_bits > 0) {
      r.cue_bits.resize(n);
      randomize(r.cue_bits, rng);
    }
    vpr::validate(r, set.header, "test record");
    set.images.push_back(std::move(r));
  }
  return set;
}

DescriptorSet read_all(vpr::io::DescriptorReader& reader) {
  DescriptorSet set;
  set.header = reader.header();
  ImageRecord r;
  while (reader.next(r)) set.images.push_back(r);
  return set;
}

std::vector<std::uint8_t> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  REQUIRE(in);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const std::string& path, const std::vector<std::uint8_t>& bytes, std::size_t n) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(n));
  REQUIRE(out);
}

std::size_t entries_in(const fs::path& dir) {
  return static_cast<std::size_t>(std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

// Sends fd 1 to a file while alive.
class CaptureStdout {
 public:
  explicit CaptureStdout(const std::string& path) {
    std::cout.flush();
    std::fflush(stdout);
    saved_ = ::dup(1);
    REQUIRE(saved_ >= 0);
    const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    REQUIRE(fd >= 0);
    REQUIRE(::dup2(fd, 1) == 1);
    ::close(fd);
  }
  ~CaptureStdout() { restore(); }
  CaptureStdout(const CaptureStdout&) = delete;
  CaptureStdout& operator=(const CaptureStdout&) = delete;
  void restore() {
    if (saved_ < 0) return;
    std::fflush(stdout);
    ::dup2(saved_, 1);
    ::close(saved_);
    saved_ = -1;
  }

 private:
  int saved_ = -1;
};

// Reading `path` must fail with a FormatError naming the file and every one of `parts`.
void expect_rejected(const std::string& path, const std::vector<std::string>& parts) {
  INFO("file " << path);
  bool thrown = false;
  try {
    auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
    read_all(*reader);
  } catch (const vpr::FormatError& e) {
    thrown = true;
    const std::string msg = e.what();
    INFO("message: " << msg);
    CHECK_THAT(msg, Contains(path));
    for (const auto& part : parts) CHECK_THAT(msg, Contains(part));
  }
  CHECK(thrown);
}

// ---------------------------------------------------------------------------------------------
// Editing HDF5 files with the C API

class H5File {
 public:
  enum Mode { edit, read_only, create };
  explicit H5File(const std::string& path, Mode mode = edit) {
    id_ = mode == create ? H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT)
                         : H5Fopen(path.c_str(), mode == edit ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT);
    REQUIRE(id_ >= 0);
  }
  ~H5File() { H5Fclose(id_); }
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;
  hid_t id() const { return id_; }

 private:
  hid_t id_ = -1;
};

void delete_attribute(const std::string& path, const char* name) {
  H5File f(path);
  REQUIRE(H5Adelete(f.id(), name) >= 0);
}

// Replaces (or creates) a root attribute with `count` values (0 = scalar) of `file_type`.
void put_attribute(hid_t loc, const char* name, hid_t file_type, hid_t mem_type, const void* value, hsize_t count = 0) {
  if (H5Aexists(loc, name) > 0) REQUIRE(H5Adelete(loc, name) >= 0);
  const hid_t space = count == 0 ? H5Screate(H5S_SCALAR) : H5Screate_simple(1, &count, nullptr);
  const hid_t a = H5Acreate2(loc, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(a >= 0);
  REQUIRE(H5Awrite(a, mem_type, value) >= 0);
  H5Aclose(a);
  H5Sclose(space);
}

// A fixed-length (or variable-length) string attribute.
void put_string_attribute(hid_t loc, const char* name, const std::string& value, bool vlen = false,
                          H5T_str_t pad = H5T_STR_NULLPAD) {
  const hid_t t = H5Tcopy(H5T_C_S1);
  if (vlen) {
    H5Tset_size(t, H5T_VARIABLE);
    H5Tset_cset(t, H5T_CSET_UTF8);
    const char* p = value.c_str();
    put_attribute(loc, name, t, t, &p);
  } else {
    const std::size_t size = value.size() + (pad == H5T_STR_NULLTERM ? 1 : 0);
    H5Tset_size(t, std::max<std::size_t>(1, size));
    H5Tset_strpad(t, pad);
    std::string stored = value;
    stored.resize(std::max<std::size_t>(1, size), '\0');
    put_attribute(loc, name, t, t, stored.data());
  }
  H5Tclose(t);
}

void put_string_attribute(const std::string& path, const char* name, const std::string& value) {
  H5File f(path);
  put_string_attribute(f.id(), name, value);
}

template <class T>
void put_number_attribute(const std::string& path, const char* name, hid_t file_type, hid_t mem_type, T value,
                          hsize_t count = 0) {
  H5File f(path);
  std::vector<T> values(std::max<hsize_t>(count, 1), value);
  put_attribute(f.id(), name, file_type, mem_type, values.data(), count);
}

void delete_link(const std::string& path, const char* name) {
  H5File f(path);
  REQUIRE(H5Ldelete(f.id(), name, H5P_DEFAULT) >= 0);
}

// Creates dataset `name` (contiguous unless dcpl says otherwise) and writes `data` if not null.
void put_dataset(hid_t loc, const char* name, hid_t file_type, const std::vector<hsize_t>& dims, hid_t mem_type,
                 const void* data, hid_t dcpl = H5P_DEFAULT) {
  const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  REQUIRE(space >= 0);
  const hid_t ds = H5Dcreate2(loc, name, file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  hsize_t total = 1;
  for (hsize_t d : dims) total *= d;
  if (data != nullptr && total > 0) REQUIRE(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0);
  H5Dclose(ds);
  H5Sclose(space);
}

void replace_dataset(const std::string& path, const char* name, hid_t file_type, const std::vector<hsize_t>& dims,
                     hid_t mem_type, const void* data) {
  H5File f(path);
  if (H5Lexists(f.id(), name, H5P_DEFAULT) > 0) REQUIRE(H5Ldelete(f.id(), name, H5P_DEFAULT) >= 0);
  put_dataset(f.id(), name, file_type, dims, mem_type, data);
}

void set_extent(const std::string& path, const char* name, const std::vector<hsize_t>& dims) {
  H5File f(path);
  const hid_t ds = H5Dopen2(f.id(), name, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  REQUIRE(H5Dset_extent(ds, dims.data()) >= 0);
  H5Dclose(ds);
}

// Writes one element at `index` (one coordinate per dimension) of dataset `name`.
void poke(const std::string& path, const char* name, const std::vector<hsize_t>& index, hid_t mem_type,
          const void* value) {
  H5File f(path);
  const hid_t ds = H5Dopen2(f.id(), name, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t space = H5Dget_space(ds);
  std::vector<hsize_t> count(index.size(), 1);
  REQUIRE(H5Sselect_hyperslab(space, H5S_SELECT_SET, index.data(), nullptr, count.data(), nullptr) >= 0);
  const hsize_t one = 1;
  const hid_t mem = H5Screate_simple(1, &one, nullptr);
  REQUIRE(H5Dwrite(ds, mem_type, mem, space, H5P_DEFAULT, value) >= 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(ds);
}

template <class T>
T peek(const std::string& path, const char* name, const std::vector<hsize_t>& index, hid_t mem_type) {
  H5File f(path, H5File::read_only);
  const hid_t ds = H5Dopen2(f.id(), name, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  const hid_t space = H5Dget_space(ds);
  std::vector<hsize_t> count(index.size(), 1);
  REQUIRE(H5Sselect_hyperslab(space, H5S_SELECT_SET, index.data(), nullptr, count.data(), nullptr) >= 0);
  const hsize_t one = 1;
  const hid_t mem = H5Screate_simple(1, &one, nullptr);
  T value{};
  REQUIRE(H5Dread(ds, mem_type, mem, space, H5P_DEFAULT, &value) >= 0);
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(ds);
  return value;
}

// A set written the way another program might: `variant` 0 is contiguous and uncompressed with
// big-endian types, other integer widths, fixed-length strings, float64 keypoint members in another
// order plus an extra member, signed bytes; variant 1 is chunked in small chunks with deflate,
// shuffle and fletcher32, variable-length strings everywhere, little-endian standard types.
void write_foreign(const std::string& path, const DescriptorSet& set, int variant) {
  H5File f(path, H5File::create);
  const Header& h = set.header;
  const bool big = variant == 0;
  const std::size_t m = set.images.size();
  std::vector<std::uint64_t> ids, offsets{0};
  std::vector<std::uint32_t> widths, heights;
  std::vector<std::string> names;
  std::vector<double> kp;  // y, x, size, angle, response, octave, class_id (7 per keypoint)
  std::vector<std::uint8_t> desc, cue_bits;
  std::vector<double> cue_values;
  for (const auto& r : set.images) {
    ids.push_back(r.id);
    widths.push_back(r.width);
    heights.push_back(r.height);
    names.push_back(r.name);
    offsets.push_back(offsets.back() + r.size());
    for (const auto& k : r.keypoints)
      for (double v : {double{k.y}, double{k.x}, double{k.size}, double{k.angle}, double{k.response},
                       static_cast<double>(k.octave), -1.0})
        kp.push_back(v);
    const auto d = r.descriptors.to_bytes();
    desc.insert(desc.end(), d.begin(), d.end());
    const auto c = r.cue_bits.to_bytes();
    cue_bits.insert(cue_bits.end(), c.begin(), c.end());
    for (float v : r.cue_values) cue_values.push_back(v);
  }
  const hsize_t t = offsets.back();

  // Attributes
  if (big) {
    put_string_attribute(f.id(), "vpr_format", "vpr-descriptor-set", true);
    const std::int64_t major = 1;
    put_attribute(f.id(), "version_major", H5T_STD_I64BE, H5T_NATIVE_INT64, &major);
    const std::uint8_t minor = 0;
    const hsize_t one = 1;
    put_attribute(f.id(), "version_minor", H5T_STD_U8LE, H5T_NATIVE_UINT8, &minor, one);
    put_string_attribute(f.id(), "header", vpr::to_json(h).dump(2), true);
    put_string_attribute(f.id(), "descriptor_type", h.descriptor, false, H5T_STR_SPACEPAD);
    const std::int64_t bits = h.descriptor_bits;
    put_attribute(f.id(), "descriptor_bits", H5T_STD_I64BE, H5T_NATIVE_INT64, &bits);
  } else {
    put_string_attribute(f.id(), "vpr_format", "vpr-descriptor-set", false, H5T_STR_NULLTERM);
    const std::uint16_t major = 1, minor = 0;
    put_attribute(f.id(), "version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, &major);
    put_attribute(f.id(), "version_minor", H5T_STD_U16LE, H5T_NATIVE_UINT16, &minor);
    put_string_attribute(f.id(), "header", vpr::to_json(h).dump(), true);
    put_string_attribute(f.id(), "descriptor_type", h.descriptor, true);
    const std::uint32_t bits = h.descriptor_bits;
    put_attribute(f.id(), "descriptor_bits", H5T_STD_U32LE, H5T_NATIVE_UINT32, &bits);
  }

  auto dcpl_for = [&](std::size_t rank, hsize_t cols, bool vlen) {
    if (big) return H5Pcopy(H5P_DATASET_CREATE_DEFAULT);
    const hid_t p = H5Pcreate(H5P_DATASET_CREATE);
    const hsize_t chunk[2] = {3, cols};
    H5Pset_chunk(p, static_cast<int>(rank), chunk);
    if (!vlen) H5Pset_shuffle(p);  // HDF5 refuses shuffle and fletcher32 on variable-length data
    H5Pset_deflate(p, 6);
    if (!vlen) H5Pset_fletcher32(p);
    return p;
  };
  auto put = [&](hid_t loc, const char* name, hid_t file_type, const std::vector<hsize_t>& dims, hid_t mem_type,
                 const void* data) {
    // Chunked datasets need non-zero chunk dims: a 0-row dataset gets an unlimited first dimension.
    const hid_t dcpl = dcpl_for(dims.size(), dims.size() > 1 ? dims[1] : 1, H5Tis_variable_str(file_type) > 0);
    if (big) {
      put_dataset(loc, name, file_type, dims, mem_type, data, dcpl);
    } else {
      std::vector<hsize_t> maxdims = dims;
      maxdims[0] = H5S_UNLIMITED;
      const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data());
      const hid_t ds = H5Dcreate2(loc, name, file_type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
      REQUIRE(ds >= 0);
      if (dims[0] > 0 && data != nullptr) REQUIRE(H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) >= 0);
      H5Dclose(ds);
      H5Sclose(space);
    }
    H5Pclose(dcpl);
  };

  const hid_t images = H5Gcreate2(f.id(), "images", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  put(images, "id", big ? H5T_STD_U32BE : H5T_STD_U64LE, {m}, H5T_NATIVE_UINT64, ids.data());
  put(images, "width", big ? H5T_STD_U16BE : H5T_STD_U32LE, {m}, H5T_NATIVE_UINT32, widths.data());
  put(images, "height", big ? H5T_STD_I32BE : H5T_STD_U32LE, {m}, H5T_NATIVE_UINT32, heights.data());
  put(images, "keypoint_offset", big ? H5T_STD_I64BE : H5T_STD_U64LE, {m + 1}, H5T_NATIVE_UINT64, offsets.data());
  if (big) {
    std::size_t longest = 1;
    for (const auto& n : names) longest = std::max(longest, n.size() + 3);
    std::vector<char> fixed(m * longest, '\0');
    for (std::size_t i = 0; i < m; ++i) std::memcpy(fixed.data() + i * longest, names[i].data(), names[i].size());
    const hid_t st = H5Tcopy(H5T_C_S1);
    H5Tset_size(st, longest);
    H5Tset_strpad(st, H5T_STR_NULLPAD);
    H5Tset_cset(st, H5T_CSET_UTF8);
    put(images, "name", st, {m}, st, fixed.data());
    H5Tclose(st);
  } else {
    std::vector<const char*> ptrs;
    for (const auto& n : names) ptrs.push_back(n.c_str());
    const hid_t st = H5Tcopy(H5T_C_S1);
    H5Tset_size(st, H5T_VARIABLE);
    H5Tset_cset(st, H5T_CSET_UTF8);
    put(images, "name", st, {m}, st, ptrs.data());
    H5Tclose(st);
  }
  H5Gclose(images);

  // Keypoints: y first, float64 (big-endian in variant 0), int64 octave, an extra member.
  const hid_t ft = H5Tcreate(H5T_COMPOUND, 7 * 8);
  const hid_t f64 = big ? H5T_IEEE_F64BE : H5T_IEEE_F64LE;
  const char* member_names[] = {"y", "x", "size", "angle", "response", "octave", "class_id"};
  for (std::size_t k = 0; k < 7; ++k)
    H5Tinsert(ft, member_names[k], 8 * k, k == 5 ? (big ? H5T_STD_I64BE : H5T_STD_I64LE) : f64);
  const hid_t mt = H5Tcreate(H5T_COMPOUND, 7 * 8);
  for (std::size_t k = 0; k < 7; ++k)
    H5Tinsert(mt, member_names[k], 8 * k, k == 5 ? H5T_NATIVE_INT64 : H5T_NATIVE_DOUBLE);
  std::vector<unsigned char> kp_mem(kp.size() * 8);
  for (std::size_t i = 0; i < kp.size(); ++i) {
    if (i % 7 == 5) {
      const auto o = static_cast<std::int64_t>(kp[i]);
      std::memcpy(kp_mem.data() + 8 * i, &o, 8);
    } else {
      std::memcpy(kp_mem.data() + 8 * i, &kp[i], 8);
    }
  }
  put(f.id(), "keypoints", ft, {t}, mt, kp_mem.data());
  H5Tclose(ft);
  H5Tclose(mt);

  put(f.id(), "descriptors", big ? H5T_STD_I8LE : H5T_STD_U8LE, {t, vpr::bytes_for(h.descriptor_bits)},
      big ? H5T_NATIVE_SCHAR : H5T_NATIVE_UCHAR, desc.data());
  if (!h.cue_values.empty() || h.cue_bits > 0) {
    const hid_t cues = H5Gcreate2(f.id(), "cues", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (!h.cue_values.empty())
      put(cues, "values", big ? H5T_IEEE_F64BE : H5T_IEEE_F32LE, {t, h.cue_values.size()}, H5T_NATIVE_DOUBLE,
          cue_values.data());
    if (h.cue_bits > 0)
      put(cues, "bits", big ? H5T_STD_I8LE : H5T_STD_U8LE, {t, vpr::bytes_for(h.cue_bits)},
          big ? H5T_NATIVE_SCHAR : H5T_NATIVE_UCHAR, cue_bits.data());
    H5Gclose(cues);
  }
}

// The set used by the rejection tests: 486-bit descriptors (6 used bits in the last byte), 20 cue
// bits (4 in the last byte), two cue value channels, images with 3, 0 and 5 keypoints.
Shape rejection_shape() {
  Shape s;
  s.base_bits = 486;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {3, 0, 5};
  s.seed = 7;
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Round trips

TEST_CASE("hdf5: round trip of every width with 0, 1 and several images", "[hdf5]") {
  const std::uint32_t bits = GENERATE(1U, 64U, 128U, 256U, 486U, 512U, 768U);
  const std::size_t images = GENERATE(std::size_t{0}, std::size_t{1}, std::size_t{4});
  Shape s;
  if (bits == 768) {  // 512 + a 16-bit cue appended 16 times
    s.base_bits = 512;
    s.kc_bits = 16;
    s.kc_weight = 16;
  } else {
    s.base_bits = bits;
  }
  const std::vector<std::size_t> counts{7, 0, 13, 1};
  s.keypoints.assign(counts.begin(), counts.begin() + static_cast<std::ptrdiff_t>(images));
  s.seed = bits * 10 + images;
  const DescriptorSet set = make_set(s);
  INFO("bits " << bits << ", images " << images);

  ScratchDir dir;
  const std::string path = dir.file("set.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  CHECK(entries_in(dir.path()) == 1);  // no temporary left behind
  CHECK(vpr::io::read_set(path) == set);

  auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
  CHECK(reader->encoding() == Encoding::hdf5);
  CHECK(reader->version() == vpr::kDescriptorSetVersion);
  REQUIRE(reader->image_count().has_value());
  CHECK(*reader->image_count() == images);
  CHECK(read_all(*reader) == set);

  auto image_reader = vpr::io::detail::make_hdf5_reader_image(file_bytes(path), "stdin");
  CHECK(*image_reader->image_count() == images);
  CHECK(read_all(*image_reader) == set);
}

TEST_CASE("hdf5: round trip of cue layouts, cue values, cue bits and history", "[hdf5]") {
  Shape s;
  s.base_bits = 256;
  s.kc_bits = 16;
  s.kc_weight = 16;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {4, 0, 11, 0, 0, 2};
  s.seed = 42;
  const DescriptorSet set = make_set(s);
  REQUIRE(set.header.descriptor_bits == 512);

  ScratchDir dir;
  const std::string path = dir.file("cues.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  const DescriptorSet back = vpr::io::read_set(path);
  CHECK(back.header == set.header);
  CHECK(back == set);

  // The root attributes are exactly the spec's.
  H5File f(path, H5File::read_only);
  const hid_t a = H5Aopen(f.id(), "header", H5P_DEFAULT);
  const hid_t t = H5Aget_type(a);
  CHECK(H5Tget_class(t) == H5T_STRING);
  CHECK(H5Tis_variable_str(t) == 0);
  CHECK(H5Tget_cset(t) == H5T_CSET_UTF8);
  std::string text(H5Tget_size(t), '\0');
  REQUIRE(H5Aread(a, t, text.data()) >= 0);
  CHECK(text == vpr::to_json(set.header).dump());
  H5Tclose(t);
  H5Aclose(a);
  for (const char* name : {"version_major", "version_minor"}) {
    const hid_t v = H5Aopen(f.id(), name, H5P_DEFAULT);
    const hid_t vt = H5Aget_type(v);
    CHECK(H5Tequal(vt, H5T_STD_U16LE) > 0);
    H5Tclose(vt);
    H5Aclose(v);
  }
  const hid_t b = H5Aopen(f.id(), "descriptor_bits", H5P_DEFAULT);
  const hid_t bt = H5Aget_type(b);
  CHECK(H5Tequal(bt, H5T_STD_U32LE) > 0);
  std::uint32_t stored_bits = 0;
  REQUIRE(H5Aread(b, H5T_NATIVE_UINT32, &stored_bits) >= 0);
  CHECK(stored_bits == 512);
  H5Tclose(bt);
  H5Aclose(b);

  // Every dataset is chunked, extendible and deflated; keypoints have the named compound members.
  for (const char* name : {"images/id", "images/name", "images/width", "images/height", "images/keypoint_offset",
                           "keypoints", "descriptors", "cues/values", "cues/bits"}) {
    INFO(name);
    const hid_t ds = H5Dopen2(f.id(), name, H5P_DEFAULT);
    REQUIRE(ds >= 0);
    const hid_t dcpl = H5Dget_create_plist(ds);
    CHECK(H5Pget_layout(dcpl) == H5D_CHUNKED);
    bool deflate = false;
    for (int k = 0; k < H5Pget_nfilters(dcpl); ++k) {
      unsigned flags = 0;
      std::size_t nelmts = 0;
      unsigned cd[4];
      char fname[32];
      unsigned config = 0;
      if (H5Pget_filter2(dcpl, static_cast<unsigned>(k), &flags, &nelmts, cd, sizeof fname, fname, &config) ==
          H5Z_FILTER_DEFLATE)
        deflate = true;
    }
    CHECK(deflate);
    const hid_t space = H5Dget_space(ds);
    hsize_t maxdims[2] = {0, 0};
    H5Sget_simple_extent_dims(space, nullptr, maxdims);
    CHECK(maxdims[0] == H5S_UNLIMITED);
    H5Sclose(space);
    H5Pclose(dcpl);
    H5Dclose(ds);
  }
  const hid_t kp = H5Dopen2(f.id(), "keypoints", H5P_DEFAULT);
  const hid_t kt = H5Dget_type(kp);
  CHECK(H5Tget_size(kt) == 24);
  CHECK(H5Tget_nmembers(kt) == 6);
  for (const char* member : {"x", "y", "size", "angle", "response"}) {
    const int index = H5Tget_member_index(kt, member);
    REQUIRE(index >= 0);
    const hid_t mt = H5Tget_member_type(kt, static_cast<unsigned>(index));
    CHECK(H5Tequal(mt, H5T_IEEE_F32LE) > 0);
    H5Tclose(mt);
  }
  const hid_t ot = H5Tget_member_type(kt, static_cast<unsigned>(H5Tget_member_index(kt, "octave")));
  CHECK(H5Tequal(ot, H5T_STD_I32LE) > 0);
  H5Tclose(ot);
  H5Tclose(kt);
  H5Dclose(kp);
  const hid_t names = H5Dopen2(f.id(), "images/name", H5P_DEFAULT);
  const hid_t nt = H5Dget_type(names);
  CHECK(H5Tis_variable_str(nt) > 0);
  CHECK(H5Tget_cset(nt) == H5T_CSET_UTF8);
  H5Tclose(nt);
  H5Dclose(names);
}

TEST_CASE("hdf5: records spanning many chunks", "[hdf5]") {
  Shape s;
  s.base_bits = 256;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {20000, 0, 15000, 1, 17000};
  s.seed = 5;
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("big.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
  CHECK(read_all(*reader) == set);
  CHECK(peek<std::uint64_t>(path, "images/keypoint_offset", {5}, H5T_NATIVE_UINT64) == 52001);
}

TEST_CASE("hdf5: a header larger than 64 KiB", "[hdf5]") {
  Shape s;
  s.keypoints = {2, 3};
  DescriptorSet set = make_set(s);
  vpr::ProvenanceEntry e;
  e.program = "vpr-extract";
  e.version = "0.1.0";
  e.time = "2026-12-13T09:30:00Z";
  for (int i = 0; i < 4000; ++i) e.argv.push_back("/data/some/long/path/to/images/frame_" + std::to_string(i) + ".png");
  set.header.history.push_back(e);
  REQUIRE(vpr::to_json(set.header).dump().size() > 100000);
  ScratchDir dir;
  const std::string path = dir.file("long.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  CHECK(vpr::io::read_set(path) == set);
}

TEST_CASE("hdf5: writing to stdout sends a complete file image", "[hdf5]") {
  Shape s;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {6, 0, 3};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string out = dir.file("stdout.h5");
  {
    CaptureStdout capture(out);
    vpr::io::write_set("-", Encoding::hdf5, set);
  }
  const auto bytes = file_bytes(out);
  REQUIRE(bytes.size() > 8);
  CHECK(vpr::io::detect_encoding(bytes) == Encoding::hdf5);
  auto reader = vpr::io::detail::make_hdf5_reader_image(bytes, "stdin");
  CHECK(reader->name() == "stdin");
  CHECK(read_all(*reader) == set);
  CHECK(vpr::io::read_set(out) == set);

  SECTION("two in-memory writers at once") {
    const std::string out2 = dir.file("stdout2.h5");
    CaptureStdout capture(out2);
    auto w1 = vpr::io::detail::make_hdf5_writer("-", set.header);
    auto w2 = vpr::io::detail::make_hdf5_writer("-", set.header);
    w1->write(set.images[0]);
    w2->write(set.images[1]);
    w2.reset();  // destroyed without finish: writes nothing
    w1->finish();
    capture.restore();
    auto r = vpr::io::detail::make_hdf5_reader_image(file_bytes(out2), "stdin");
    DescriptorSet expected{set.header, {set.images[0]}};
    CHECK(read_all(*r) == expected);
  }
}

TEST_CASE("hdf5: the same set gives byte-identical files, on disk and on stdout", "[hdf5]") {
  Shape s;
  s.kc_bits = 16;
  s.kc_weight = 2;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {3, 0, 8};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string first = dir.file("first.h5"), second = dir.file("second.h5"), piped = dir.file("piped.h5");
  vpr::io::write_set(first, Encoding::hdf5, set);
  vpr::io::write_set(second, Encoding::hdf5, set);
  {
    CaptureStdout capture(piped);
    vpr::io::write_set("-", Encoding::hdf5, set);
  }
  CHECK(file_bytes(first) == file_bytes(second));
  CHECK(file_bytes(first) == file_bytes(piped));
  // Object headers carry no timestamps (which would differ between runs a second apart).
  H5File f(first, H5File::read_only);
  for (const char* name :
       {"/", "images", "images/id", "images/name", "keypoints", "descriptors", "cues", "cues/bits"}) {
    INFO(name);
    H5O_info_t info;
    REQUIRE(H5Oget_info_by_name2(f.id(), name, &info, H5O_INFO_TIME, H5P_DEFAULT) >= 0);
    CHECK(info.mtime == 0);
    CHECK(info.ctime == 0);
    CHECK(info.btime == 0);
  }
}

TEST_CASE("hdf5: several file images open at once", "[hdf5]") {
  Shape s;
  s.keypoints = {2, 5};
  const DescriptorSet one = make_set(s);
  s.keypoints = {1, 0, 4};
  s.base_bits = 128;
  s.seed = 77;
  const DescriptorSet two = make_set(s);
  ScratchDir dir;
  vpr::io::write_set(dir.file("one.h5"), Encoding::hdf5, one);
  vpr::io::write_set(dir.file("two.h5"), Encoding::hdf5, two);
  auto r1 = vpr::io::detail::make_hdf5_reader_image(file_bytes(dir.file("one.h5")), "one");
  auto r2 = vpr::io::detail::make_hdf5_reader_image(file_bytes(dir.file("two.h5")), "two");
  auto r3 = vpr::io::detail::make_hdf5_reader_file(dir.file("one.h5"), "one again");
  CHECK(r1->header() == one.header);
  CHECK(r2->header() == two.header);
  ImageRecord a, b;
  REQUIRE(r1->next(a));
  REQUIRE(r2->next(b));
  CHECK(a == one.images[0]);
  CHECK(b == two.images[0]);
  DescriptorSet rest_two = read_all(*r2);
  CHECK(rest_two.images == std::vector<ImageRecord>(two.images.begin() + 1, two.images.end()));
  REQUIRE(r1->next(a));
  CHECK(a == one.images[1]);
  CHECK_FALSE(r1->next(a));
  CHECK_FALSE(r1->next(a));  // stays at the end
  CHECK(read_all(*r3) == one);
}

TEST_CASE("hdf5: a writer destroyed without finish leaves no file", "[hdf5]") {
  Shape s;
  s.keypoints = {4, 2};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("unfinished.h5");
  SECTION("after some records") {
    auto writer = vpr::io::open_writer(path, Encoding::hdf5, set.header);
    writer->write(set.images[0]);
    writer->write(set.images[1]);
    writer.reset();
  }
  SECTION("without records") {
    auto writer = vpr::io::detail::make_hdf5_writer(path, set.header);
    writer.reset();
  }
  SECTION("to stdout") {
    const std::string out = dir.file("stdout.bin");
    {
      CaptureStdout capture(out);
      auto writer = vpr::io::detail::make_hdf5_writer("-", set.header);
      writer->write(set.images[0]);
    }
    CHECK(fs::file_size(out) == 0);
    fs::remove(out);
  }
  CHECK_FALSE(fs::exists(path));
  CHECK(entries_in(dir.path()) == 0);
}

TEST_CASE("hdf5: an existing file is replaced only by a finished writer", "[hdf5]") {
  Shape s;
  s.keypoints = {1};
  const DescriptorSet old_set = make_set(s);
  s.keypoints = {2, 2};
  s.seed = 9;
  const DescriptorSet new_set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("db.h5");
  vpr::io::write_set(path, Encoding::hdf5, old_set);
  {
    auto writer = vpr::io::detail::make_hdf5_writer(path, new_set.header);
    writer->write(new_set.images[0]);
  }
  CHECK(vpr::io::read_set(path) == old_set);
  vpr::io::write_set(path, Encoding::hdf5, new_set);
  CHECK(vpr::io::read_set(path) == new_set);
  CHECK(entries_in(dir.path()) == 1);
}

TEST_CASE("hdf5: the writer validates what it is given", "[hdf5]") {
  Shape s;
  s.keypoints = {3, 1};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("checked.h5");
  auto writer = vpr::io::detail::make_hdf5_writer(path, set.header);

  ImageRecord wrong_width = set.images[0];
  wrong_width.descriptors = vpr::BitMatrix(128, wrong_width.size());
  CHECK_THROWS_AS(writer->write(wrong_width), vpr::FormatError);
  ImageRecord wrong_rows = set.images[0];
  wrong_rows.keypoints.pop_back();
  CHECK_THROWS_AS(writer->write(wrong_rows), vpr::FormatError);
  ImageRecord nul_name = set.images[0];
  nul_name.name = std::string("a\0b", 3);
  CHECK_THROWS_WITH(writer->write(nul_name), Contains("NUL") && Contains("checked.h5"));
  ImageRecord nan_keypoint = set.images[0];
  nan_keypoint.keypoints[1].x = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_AS(writer->write(nan_keypoint), vpr::FormatError);

  // Rejected records leave the writer usable and the file unchanged.
  for (const auto& r : set.images) writer->write(r);
  writer->finish();
  CHECK_THROWS_AS(writer->write(set.images[0]), vpr::Error);
  CHECK(vpr::io::read_set(path) == set);

  Header bad = set.header;
  bad.base_bits = 0;
  CHECK_THROWS_AS(vpr::io::detail::make_hdf5_writer(dir.file("bad.h5"), bad), vpr::FormatError);
  CHECK_FALSE(fs::exists(dir.file("bad.h5")));
}

TEST_CASE("hdf5: a writer to a folder that does not exist fails with IoError", "[hdf5]") {
  Shape s;
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  CHECK_THROWS_AS(vpr::io::detail::make_hdf5_writer(dir.file("missing/folder/x.h5"), set.header), vpr::IoError);
}

// ---------------------------------------------------------------------------------------------
// Damaged and truncated input

TEST_CASE("hdf5: truncated input fails cleanly, never crashes", "[hdf5]") {
  Shape s;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {9, 0, 4};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("whole.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  const auto bytes = file_bytes(path);
  REQUIRE(bytes.size() > 1000);

  std::vector<std::size_t> lengths{0, 1, 7, 8, 9, 16, 30, 47, 48, 60, 100, 200, 511, 512, 1000};
  for (std::size_t n = 1024; n < bytes.size(); n += 97) lengths.push_back(n);
  for (std::size_t n = bytes.size() - std::min<std::size_t>(bytes.size(), 40); n < bytes.size(); ++n)
    lengths.push_back(n);
  std::size_t truncated = 0;
  for (std::size_t n : lengths) {
    INFO("prefix of " << n << " of " << bytes.size() << " bytes");
    std::vector<std::uint8_t> prefix(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(n));
    try {
      auto reader = vpr::io::detail::make_hdf5_reader_image(std::move(prefix), "stdin");
      read_all(*reader);
      FAIL("a prefix was accepted");
    } catch (const vpr::TruncatedError& e) {
      ++truncated;
      CHECK_THAT(std::string(e.what()), Contains("stdin") && Contains("truncated"));
    } catch (const vpr::FormatError& e) {
      CHECK_THAT(std::string(e.what()), Contains("stdin"));
    }
  }
  CHECK(truncated >= lengths.size() - 2);  // all but the shortest, which are not yet HDF5

  // The same for files on disk.
  const std::string cut = dir.file("cut.h5");
  for (std::size_t n : {std::size_t{8}, std::size_t{100}, bytes.size() / 2, bytes.size() - 1}) {
    INFO("file prefix of " << n << " bytes");
    write_bytes(cut, bytes, n);
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_file(cut, cut), vpr::TruncatedError);
    CHECK_THROWS_WITH(vpr::io::read_set(cut), Contains(cut));
  }
}

TEST_CASE("hdf5: input that is not HDF5 or not a descriptor set", "[hdf5]") {
  ScratchDir dir;
  SECTION("no HDF5 signature") {
    const std::string text = "this is not an HDF5 file at all, just some text to fill the bytes";
    CHECK_THROWS_WITH(
        vpr::io::detail::make_hdf5_reader_image(std::vector<std::uint8_t>(text.begin(), text.end()), "stdin"),
        Contains("stdin") && Contains("not an HDF5 file"));
    const std::string path = dir.file("text.h5");
    write_bytes(path, std::vector<std::uint8_t>(text.begin(), text.end()), text.size());
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_file(path, path), vpr::FormatError);
  }
  SECTION("a signature followed by garbage") {
    std::vector<std::uint8_t> junk{0x89, 'H', 'D', 'F', '\r', '\n', 0x1A, '\n'};
    std::mt19937_64 rng(3);
    for (int i = 0; i < 4000; ++i) junk.push_back(static_cast<std::uint8_t>(rng()));
    junk[8] = 0;  // superblock version 0 with random sizes
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_image(junk, "stdin"), vpr::FormatError);
  }
  SECTION("an HDF5 file of something else") {
    const std::string path = dir.file("other.h5");
    {
      H5File f(path, H5File::create);
      const std::vector<double> values{1, 2, 3};
      put_dataset(f.id(), "data", H5T_IEEE_F64LE, {3}, H5T_NATIVE_DOUBLE, values.data());
    }
    expect_rejected(path, {"attribute 'vpr_format'", "missing"});
  }
  SECTION("a missing file") {
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_file(dir.file("nope.h5"), "nope.h5"), vpr::IoError);
  }
  SECTION("a folder") {
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_file(dir.path().string(), "folder"), vpr::IoError);
  }
}

// ---------------------------------------------------------------------------------------------
// Rejections

TEST_CASE("hdf5: rejects bad root attributes", "[hdf5]") {
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  REQUIRE(vpr::io::read_set(path) == set);

  SECTION("missing attributes") {
    const char* name =
        GENERATE("vpr_format", "version_major", "version_minor", "header", "descriptor_type", "descriptor_bits");
    delete_attribute(path, name);
    expect_rejected(path, {std::string("attribute '") + name + "'", "missing"});
  }
  SECTION("wrong format tag") {
    put_string_attribute(path, "vpr_format", "vpr-index");
    expect_rejected(path, {"vpr_format", "vpr-index"});
  }
  SECTION("a newer major version") {
    put_number_attribute<std::uint16_t>(path, "version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, 2);
    CHECK_THROWS_AS(vpr::io::detail::make_hdf5_reader_file(path, path), vpr::VersionError);
    CHECK_THROWS_WITH(vpr::io::read_set(path), Contains(path) && Contains("version 2.1") && Contains("reads (1.1)"));
  }
  SECTION("a newer major version is refused before anything else is checked") {
    put_number_attribute<std::uint16_t>(path, "version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, 3);
    put_string_attribute(path, "header", "{\"a new\": \"layout\"}");
    delete_link(path, "descriptors");
    CHECK_THROWS_AS(vpr::io::read_set(path), vpr::VersionError);
  }
  SECTION("a newer minor version is read") {
    put_number_attribute<std::uint16_t>(path, "version_minor", H5T_STD_U16LE, H5T_NATIVE_UINT16, 7);
    auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
    CHECK(reader->version() == vpr::FormatVersion{1, 7});
    CHECK(read_all(*reader) == set);
  }
  SECTION("major version 0") {
    put_number_attribute<std::uint16_t>(path, "version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, 0);
    CHECK_THROWS_AS(vpr::io::read_set(path), vpr::FormatError);
  }
  SECTION("version that is not an integer") {
    put_number_attribute<double>(path, "version_major", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, 1.0);
    expect_rejected(path, {"attribute 'version_major'", "integer"});
  }
  SECTION("version out of range") {
    put_number_attribute<std::int64_t>(path, "version_minor", H5T_STD_I64LE, H5T_NATIVE_INT64, -1);
    expect_rejected(path, {"attribute 'version_minor'", "out of range"});
  }
  SECTION("version with several values") {
    put_number_attribute<std::uint16_t>(path, "version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, 1, 2);
    expect_rejected(path, {"attribute 'version_major'", "single value"});
  }
  SECTION("header that is not JSON") {
    put_string_attribute(path, "header", "{\"descriptor\": ");
    expect_rejected(path, {"attribute 'header'", "JSON"});
  }
  SECTION("header that fails the model's checks") {
    nlohmann::json j = vpr::to_json(set.header);
    j["descriptor"]["base_bits"] = 1000;
    put_string_attribute(path, "header", j.dump());
    expect_rejected(path, {"header", "base_bits"});
  }
  SECTION("header without a required key") {
    nlohmann::json j = vpr::to_json(set.header);
    j.erase("cue_values");
    put_string_attribute(path, "header", j.dump());
    expect_rejected(path, {"header", "cue_values"});
  }
  SECTION("header that is not a string") {
    put_number_attribute<std::uint32_t>(path, "header", H5T_STD_U32LE, H5T_NATIVE_UINT32, 5);
    expect_rejected(path, {"attribute 'header'", "string"});
  }
  SECTION("descriptor_type disagreeing with the header") {
    put_string_attribute(path, "descriptor_type", "brisk");
    expect_rejected(path, {"attribute 'descriptor_type'", "brisk", "orb"});
  }
  SECTION("descriptor_bits disagreeing with the header") {
    put_number_attribute<std::uint32_t>(path, "descriptor_bits", H5T_STD_U32LE, H5T_NATIVE_UINT32, 512);
    expect_rejected(path, {"attribute 'descriptor_bits'", "512", "486"});
  }
}

TEST_CASE("hdf5: rejects missing datasets", "[hdf5]") {
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  const char* name = GENERATE("images", "images/id", "images/name", "images/width", "images/height",
                              "images/keypoint_offset", "keypoints", "descriptors", "cues", "cues/values", "cues/bits");
  delete_link(path, name);
  expect_rejected(path, {"missing"});
  if (std::string(name) != "images" && std::string(name) != "cues") expect_rejected(path, {std::string("/") + name});
}

TEST_CASE("hdf5: rejects wrong types and shapes", "[hdf5]") {
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  const hsize_t m = 3, t = 8;
  const std::vector<double> doubles(1000, 1.0);
  const std::vector<std::uint64_t> u64(1000, 1);
  const std::vector<std::uint8_t> bytes(1000, 0);

  SECTION("ids that are floats") {
    replace_dataset(path, "images/id", H5T_IEEE_F64LE, {m}, H5T_NATIVE_DOUBLE, doubles.data());
    expect_rejected(path, {"/images/id", "integers", "float"});
  }
  SECTION("ids of rank 2") {
    replace_dataset(path, "images/id", H5T_STD_U64LE, {m, 1}, H5T_NATIVE_UINT64, u64.data());
    expect_rejected(path, {"/images/id", "1-dimensional"});
  }
  SECTION("names that are numbers") {
    replace_dataset(path, "images/name", H5T_STD_U32LE, {m}, H5T_NATIVE_UINT64, u64.data());
    expect_rejected(path, {"/images/name", "strings"});
  }
  SECTION("keypoints that are a plain float array") {
    replace_dataset(path, "keypoints", H5T_IEEE_F32LE, {t, 6}, H5T_NATIVE_DOUBLE, doubles.data());
    expect_rejected(path, {"/keypoints", "compound"});
  }
  SECTION("keypoints without octave") {
    const hid_t ft = H5Tcreate(H5T_COMPOUND, 20);
    const char* names[] = {"x", "y", "size", "angle", "response"};
    for (std::size_t k = 0; k < 5; ++k) H5Tinsert(ft, names[k], 4 * k, H5T_IEEE_F32LE);
    replace_dataset(path, "keypoints", ft, {t}, ft, nullptr);
    H5Tclose(ft);
    expect_rejected(path, {"/keypoints", "member 'octave' missing"});
  }
  SECTION("keypoints with a float octave") {
    const hid_t ft = H5Tcreate(H5T_COMPOUND, 24);
    const char* names[] = {"x", "y", "size", "angle", "response", "octave"};
    for (std::size_t k = 0; k < 6; ++k) H5Tinsert(ft, names[k], 4 * k, H5T_IEEE_F32LE);
    replace_dataset(path, "keypoints", ft, {t}, ft, nullptr);
    H5Tclose(ft);
    expect_rejected(path, {"/keypoints", "member 'octave'", "float"});
  }
  SECTION("keypoints of another length") {
    set_extent(path, "keypoints", {t + 2});
    expect_rejected(path, {"/"});
  }
  SECTION("descriptors of u16") {
    replace_dataset(path, "descriptors", H5T_STD_U16LE, {t, 61}, H5T_NATIVE_UINT64, u64.data());
    expect_rejected(path, {"/descriptors", "bytes"});
  }
  SECTION("descriptors of the wrong width") {
    replace_dataset(path, "descriptors", H5T_STD_U8LE, {t, 62}, H5T_NATIVE_UINT8, bytes.data());
    expect_rejected(path, {"/descriptors", "shape (8, 62)", "(8, 61)"});
  }
  SECTION("descriptors of rank 1") {
    replace_dataset(path, "descriptors", H5T_STD_U8LE, {t * 61}, H5T_NATIVE_UINT8, bytes.data());
    expect_rejected(path, {"/descriptors", "shape"});
  }
  SECTION("descriptors with fewer rows than keypoints") {
    set_extent(path, "descriptors", {t - 1, 61});
    expect_rejected(path, {"/descriptors", "shape"});
  }
  SECTION("cue values of the wrong width") {
    replace_dataset(path, "cues/values", H5T_IEEE_F32LE, {t, 3}, H5T_NATIVE_DOUBLE, doubles.data());
    expect_rejected(path, {"/cues/values", "shape"});
  }
  SECTION("cue values that are strings") {
    const hid_t st = H5Tcopy(H5T_C_S1);
    H5Tset_size(st, 4);
    replace_dataset(path, "cues/values", st, {t, 2}, st, nullptr);
    H5Tclose(st);
    expect_rejected(path, {"/cues/values", "numbers"});
  }
  SECTION("cue bits of the wrong width") {
    replace_dataset(path, "cues/bits", H5T_STD_U8LE, {t, 2}, H5T_NATIVE_UINT8, bytes.data());
    expect_rejected(path, {"/cues/bits", "shape"});
  }
  SECTION("a scalar dataset") {
    replace_dataset(path, "images/width", H5T_STD_U32LE, {}, H5T_NATIVE_UINT64, u64.data());
    expect_rejected(path, {"/images/width"});
  }
}

TEST_CASE("hdf5: rejects /images/* of different lengths", "[hdf5]") {
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  SECTION("width shorter") {
    set_extent(path, "images/width", {2});
    expect_rejected(path, {"/images/width", "2 entries", "3"});
  }
  SECTION("height longer") {
    set_extent(path, "images/height", {4});
    expect_rejected(path, {"/images/height", "4 entries"});
  }
  SECTION("names longer") {
    set_extent(path, "images/name", {4});
    expect_rejected(path, {"/images/name", "4 entries"});
  }
  SECTION("ids shorter") {
    set_extent(path, "images/id", {2});
    expect_rejected(path, {"/images/", "entries"});
  }
  SECTION("offsets without the last entry") {
    set_extent(path, "images/keypoint_offset", {3});
    expect_rejected(path, {"/images/keypoint_offset", "3 entries", "expected 4"});
  }
}

TEST_CASE("hdf5: rejects bad offsets", "[hdf5]") {
  // Offsets of the rejection set: 0, 3, 3, 8.
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  REQUIRE(peek<std::uint64_t>(path, "images/keypoint_offset", {3}, H5T_NATIVE_UINT64) == 8);
  auto set_offset = [&](hsize_t i, std::uint64_t v) {
    poke(path, "images/keypoint_offset", {i}, H5T_NATIVE_UINT64, &v);
  };
  SECTION("not starting at 0") {
    set_offset(0, 1);
    expect_rejected(path, {"/images/keypoint_offset[0]", "expected 0"});
  }
  SECTION("decreasing") {
    set_offset(2, 1);
    expect_rejected(path, {"/images/keypoint_offset[2]", "decrease"});
  }
  SECTION("past the keypoints") {
    set_offset(1, 9);
    expect_rejected(path, {"/images/keypoint_offset[1]", "past"});
  }
  SECTION("last not the keypoint count") {
    set_offset(3, 7);
    expect_rejected(path, {"/images/keypoint_offset[3]", "8"});
  }
}

TEST_CASE("hdf5: rejects bad values", "[hdf5]") {
  const DescriptorSet set = make_set(rejection_shape());
  ScratchDir dir;
  const std::string path = dir.file("bad.h5");
  vpr::io::write_set(path, Encoding::hdf5, set);
  SECTION("padding bits of a descriptor") {
    // Record 2's second keypoint is row 4; byte 60 holds bits 480..485 and two padding bits.
    auto byte = peek<std::uint8_t>(path, "descriptors", {4, 60}, H5T_NATIVE_UINT8);
    REQUIRE((byte & 0xC0) == 0);
    byte |= 0x80;
    poke(path, "descriptors", {4, 60}, H5T_NATIVE_UINT8, &byte);
    expect_rejected(path, {"/descriptors", "record 2", "padding"});
  }
  SECTION("padding bits of cue bits") {
    auto byte = peek<std::uint8_t>(path, "cues/bits", {0, 2}, H5T_NATIVE_UINT8);
    REQUIRE((byte & 0xF0) == 0);
    byte |= 0x10;
    poke(path, "cues/bits", {0, 2}, H5T_NATIVE_UINT8, &byte);
    expect_rejected(path, {"/cues/bits", "record 0", "padding"});
  }
  SECTION("a width that does not fit 32 bits") {
    const std::vector<std::uint64_t> widths{640, std::uint64_t{1} << 32, 640};
    replace_dataset(path, "images/width", H5T_STD_U64LE, {3}, H5T_NATIVE_UINT64, widths.data());
    expect_rejected(path, {"/images/width[1]", "out of range"});
  }
  SECTION("a negative id") {
    const std::vector<std::int64_t> ids{3, -13, 23};
    replace_dataset(path, "images/id", H5T_STD_I64LE, {3}, H5T_NATIVE_INT64, ids.data());
    expect_rejected(path, {"/images/id[1]", "out of range"});
  }
  SECTION("a non-finite keypoint") {
    // Keypoint row 5 is in record 2; write NaN into its x through a one-member memory type.
    const hid_t mt = H5Tcreate(H5T_COMPOUND, sizeof(float));
    H5Tinsert(mt, "x", 0, H5T_NATIVE_FLOAT);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    poke(path, "keypoints", {5}, mt, &nan);
    H5Tclose(mt);
    expect_rejected(path, {"record 2", "keypoints", "non-finite"});
  }
  SECTION("a non-finite cue value") {
    const float inf = std::numeric_limits<float>::infinity();
    poke(path, "cues/values", {1, 1}, H5T_NATIVE_FLOAT, &inf);
    expect_rejected(path, {"record 0", "cue_values", "non-finite"});
  }
  SECTION("a name with a line break") {
    const char* bad = "two\nlines";
    const hid_t vt = H5Tcopy(H5T_C_S1);
    H5Tset_size(vt, H5T_VARIABLE);
    H5Tset_cset(vt, H5T_CSET_UTF8);
    poke(path, "images/name", {2}, vt, &bad);
    H5Tclose(vt);
    expect_rejected(path, {"record 2", "name"});
  }
}

// ---------------------------------------------------------------------------------------------
// Files from other writers

TEST_CASE("hdf5: reads files written by other programs", "[hdf5]") {
  const int variant = GENERATE(0, 1);
  Shape s;
  s.base_bits = 486;
  s.weighted_bits = 20;
  s.cue_values = true;
  s.keypoints = {5, 0, 8, 1};
  s.seed = 11;
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("foreign.h5");
  write_foreign(path, set, variant);
  INFO("variant " << variant);
  auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
  CHECK(reader->header() == set.header);
  CHECK(read_all(*reader) == set);
  auto image_reader = vpr::io::detail::make_hdf5_reader_image(file_bytes(path), "stdin");
  CHECK(read_all(*image_reader) == set);
}

TEST_CASE("hdf5: reads a foreign file without keypoints", "[hdf5]") {
  const int variant = GENERATE(0, 1);
  Shape s;
  s.keypoints = {0, 0};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string path = dir.file("empty.h5");
  write_foreign(path, set, variant);
  CHECK(vpr::io::read_set(path) == set);
}

// formats/descriptor-set-hdf5.md: a file on disk is read record by record through hyperslabs, so
// a file much larger than a chunk (and than the reader's chunk caches) is read in bounded memory.
TEST_CASE("hdf5: a file much larger than a chunk is read chunk by chunk in bounded memory", "[hdf5][limits]") {
  Shape s;
  s.base_bits = 512;
  s.keypoints = {2000};
  const DescriptorSet one = make_set(s);  // one record of 2000 keypoints, written 450 times
  constexpr std::size_t kRecords = 450;
  ScratchDir dir;
  const std::string path = dir.file("large.h5");
  {
    auto writer = vpr::io::open_writer(path, Encoding::hdf5, one.header);
    ImageRecord r = one.images[0];
    std::mt19937_64 rng(9);
    for (std::size_t i = 0; i < kRecords; ++i) {
      r.id = i;
      randomize(r.descriptors, rng);  // incompressible: the file holds every byte
      writer->write(r);
    }
    writer->finish();
  }
  const auto file_size = fs::file_size(path);
  constexpr std::uint64_t kBound = 16U << 20;  // measured: 11.6 MB (chunk caches, one record)
  REQUIRE(file_size > 3 * kBound);             // 450 x 2000 x (64 + 24) bytes, the keypoints compressed: 60 MB
  std::size_t records = 0;
  const auto probe = vpr::test::probe_memory([&] {
    auto reader = vpr::io::open_reader(path);
    ImageRecord r;
    while (reader->next(r)) ++records;
    if (records != kRecords) throw std::runtime_error("read " + std::to_string(records) + " records");
  });
  INFO(probe.message);
  INFO("peak growth " << probe.peak_growth << " bytes reading a file of " << file_size);
  CHECK(probe.outcome == vpr::test::MemoryProbe::Outcome::returned);
  if (vpr::test::kMemoryMeasurable) CHECK(probe.peak_growth < kBound);
}

// formats/descriptor-set-hdf5.md, "What a reader accepts": declared sizes are checked against the
// bytes stored before anything is allocated for them.
TEST_CASE("hdf5: small files declaring huge datasets or chunks fail cleanly in bounded memory", "[hdf5][limits]") {
  Shape s;
  s.keypoints = {10};
  ScratchDir dir;
  const std::string path = dir.file("huge.h5");
  vpr::io::write_set(path, Encoding::hdf5, make_set(s));
  std::string expect;
  SECTION("10^9 keypoint rows declared, 10 stored") {
    const hsize_t rows = 1000000000;
    set_extent(path, "keypoints", {rows});
    set_extent(path, "descriptors", {rows, 32});
    const std::uint64_t end = rows;
    poke(path, "images/keypoint_offset", {1}, H5T_NATIVE_UINT64, &end);
    expect = "/keypoints: declares 24000000000 bytes of data but stores";
  }
  SECTION("descriptor chunks of 128 MiB") {
    H5File f(path);
    REQUIRE(H5Ldelete(f.id(), "descriptors", H5P_DEFAULT) >= 0);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    const hsize_t chunk[2] = {hsize_t{1} << 22, 32};
    REQUIRE(H5Pset_chunk(dcpl, 2, chunk) >= 0);
    REQUIRE(H5Pset_deflate(dcpl, 1) >= 0);
    const hsize_t dims[2] = {10, 32}, maxdims[2] = {H5S_UNLIMITED, 32};
    const hid_t space = H5Screate_simple(2, dims, maxdims);
    const hid_t ds = H5Dcreate2(f.id(), "descriptors", H5T_STD_U8LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    REQUIRE(ds >= 0);
    const std::vector<std::uint8_t> zeros(10 * 32, 0);
    REQUIRE(H5Dwrite(ds, H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, zeros.data()) >= 0);
    H5Dclose(ds);
    H5Sclose(space);
    H5Pclose(dcpl);
    expect = "/descriptors: chunks of 134217728 bytes exceed the reader's limit of 64 MiB";
  }
  REQUIRE(fs::file_size(path) < (1U << 20));
  for (const bool image : {false, true}) {
    const auto probe = vpr::test::probe_memory([&] {
      auto reader = image ? vpr::io::detail::make_hdf5_reader_image(file_bytes(path), "stdin")
                          : vpr::io::detail::make_hdf5_reader_file(path, path);
      ImageRecord r;
      while (reader->next(r)) {
      }
    });
    INFO(probe.message);
    INFO("peak growth " << probe.peak_growth);
    CHECK(probe.outcome == vpr::test::MemoryProbe::Outcome::vpr_error);
    CHECK_THAT(probe.message, Contains(expect));
    if (vpr::test::kMemoryMeasurable) CHECK(probe.peak_growth < (32U << 20));
  }
}

// tests/fuzz/README.md: HDF5 1.10.8 copies a global heap object of the size the heap declares,
// unchecked; one changed byte of a name's size crashes it. The reader's checking process turns
// that into a FormatError, from a file and from a pipe alike.
TEST_CASE("hdf5: a file that crashes the HDF5 library is a FormatError, not a crash", "[hdf5][fuzz]") {
  const std::string path =
      std::string(VPR_SOURCE_DIR) + "/tests/fuzz/regressions/hdf5/global-heap-object-size-name0.h5";
  REQUIRE(fs::exists(path));
  const auto image = file_bytes(path);
  for (const bool from_image : {false, true}) {
    const auto probe = vpr::test::probe_memory([&] {
      auto reader = from_image ? vpr::io::detail::make_hdf5_reader_image(image, "stdin")
                               : vpr::io::detail::make_hdf5_reader_file(path, path);
      ImageRecord r;
      while (reader->next(r)) {
      }
    });
    INFO(probe.message);
    CHECK(probe.outcome == vpr::test::MemoryProbe::Outcome::vpr_error);
    CHECK_THAT(probe.message, Contains("malformed HDF5 file: the HDF5 library crashed ("));
  }
}

// formats/descriptor-set-hdf5.md, "What a reader accepts of the storage": the data is in the file.
TEST_CASE("hdf5: datasets stored in external files are refused", "[hdf5][limits]") {
  Shape s;
  s.keypoints = {4, 2};
  ScratchDir dir;
  const std::string path = dir.file("external.h5");
  vpr::io::write_set(path, Encoding::hdf5, make_set(s));
  {
    H5File f(path);
    REQUIRE(H5Ldelete(f.id(), "images/width", H5P_DEFAULT) >= 0);
    const hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    REQUIRE(H5Pset_external(dcpl, dir.file("widths.raw").c_str(), 0, 8) >= 0);
    const std::uint32_t widths[2] = {640, 640};
    put_dataset(f.id(), "images/width", H5T_STD_U32LE, {2}, H5T_NATIVE_UINT32, widths, dcpl);
    H5Pclose(dcpl);
  }
  REQUIRE(fs::exists(dir.file("widths.raw")));
  expect_rejected(path, {"/images/width", "stored in external files"});
}

// The same section: links that leave the file are refused before HDF5 follows them; soft links inside
// the file are read.
TEST_CASE("hdf5: external links are refused, soft links inside the file are followed", "[hdf5][limits]") {
  Shape s;
  s.keypoints = {4, 2};
  const DescriptorSet set = make_set(s);
  ScratchDir dir;
  const std::string other = dir.file("other.h5");
  vpr::io::write_set(other, Encoding::hdf5, set);
  const auto linked = [&](const std::string& name, const std::function<void(hid_t)>& edit) {
    const std::string path = dir.file(name);
    vpr::io::write_set(path, Encoding::hdf5, set);
    H5File f(path);
    edit(f.id());
    return path;
  };
  // /descriptors an external link to the other file's.
  std::string path = linked("external.h5", [&](hid_t f) {
    REQUIRE(H5Ldelete(f, "descriptors", H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_external(other.c_str(), "/descriptors", f, "descriptors", H5P_DEFAULT, H5P_DEFAULT) >= 0);
  });
  expect_rejected(path, {"/descriptors: an external link to '" + other + "', object '/descriptors'",
                         "data outside the file is refused"});
  // A soft link in this file whose path goes through an external link to a group of the other file.
  path = linked("soft-to-external.h5", [&](hid_t f) {
    REQUIRE(H5Ldelete(f, "images/width", H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_external(other.c_str(), "/images", f, "elsewhere", H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("/elsewhere/width", f, "images/width", H5P_DEFAULT, H5P_DEFAULT) >= 0);
  });
  expect_rejected(path, {"/elsewhere: an external link", "data outside the file is refused"});
  // Soft links inside the file, absolute and relative, are read as the objects they name.
  path = linked("soft.h5", [&](hid_t f) {
    REQUIRE(H5Lmove(f, "descriptors", f, "moved", H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("/moved", f, "descriptors", H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Lmove(f, "images/width", f, "images/w", H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("w", f, "images/width", H5P_DEFAULT, H5P_DEFAULT) >= 0);
  });
  {
    auto reader = vpr::io::detail::make_hdf5_reader_file(path, path);
    CHECK(read_all(*reader) == set);
  }
  // A cycle of soft links ends at the limit.
  path = linked("soft-cycle.h5", [&](hid_t f) {
    REQUIRE(H5Ldelete(f, "descriptors", H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("/loop", f, "descriptors", H5P_DEFAULT, H5P_DEFAULT) >= 0);
    REQUIRE(H5Lcreate_soft("/descriptors", f, "loop", H5P_DEFAULT, H5P_DEFAULT) >= 0);
  });
  expect_rejected(path, {"more than 16 soft links to follow"});
}

// A header nested past the JSON limit is the header's error, also through the checking child
// process (not "the HDF5 library crashed").
TEST_CASE("hdf5: a header nested too deep is a named FormatError", "[hdf5]") {
  ScratchDir dir;
  const std::string path = dir.file("deep.h5");
  Shape s;
  s.keypoints = {1};
  const DescriptorSet set = make_set(s);
  vpr::io::write_set(path, Encoding::hdf5, set);
  // Inside the extractor object, which the reader keeps (copying it recursed once per level).
  std::string header = to_json(set.header).dump();
  const auto at = header.find("\"extractor\":{");
  REQUIRE(at != std::string::npos);
  header.insert(at + 13, "\"deep\":" + std::string(150000, '[') + std::string(150000, ']') + ",");
  put_string_attribute(path, "header", header);
  expect_rejected(path, {"attribute 'header': JSON nested deeper than 128 levels"});
}

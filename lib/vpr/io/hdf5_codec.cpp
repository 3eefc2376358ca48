// Implements formats/descriptor-set-hdf5.md
//
// The HDF5 encoding of a descriptor set: root attributes carry the header, flat row-offset datasets
// carry the records. The writer appends record by record to chunked, extendible datasets (constant
// memory); the reader reads record by record through hyperslabs (files larger than memory work) and
// accepts any storage layout and any numeric types HDF5 can convert to ours. hdf5.h stays in here.
#include <vpr/io/codecs.hpp>

#include <hdf5.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>
#include <vpr/io/byte_io.hpp>

// Defined by the sanitizer runtimes only (weak: null in a normal build).
extern "C" void __sanitizer_set_death_callback(void (*callback)()) __attribute__((weak));

namespace vpr::io::detail {

namespace {

// ---------------------------------------------------------------------------------------------
// Constants of the encoding (formats/descriptor-set-hdf5.md)

constexpr const char* kFormatTag = "vpr-descriptor-set";
constexpr hsize_t kImageChunkRows = 4096;      // /images/*
constexpr hsize_t kKeypointChunkRows = 16384;  // per-keypoint datasets, at most kMaxChunkBytes
constexpr std::size_t kMaxChunkBytes = 1U << 20;
constexpr std::size_t kWriterChunkCache = 4U << 20;  // per dataset: several whole chunks
constexpr std::size_t kReaderMinChunkCache = 4U << 20;
// What the reader accepts of a dataset's storage (formats/descriptor-set-hdf5.md, "What a reader
// accepts"): chunks of at most kReaderMaxChunkBytes (HDF5 allocates a whole chunk to read any part
// of it), and at most kMaxExpansion times the bytes a dataset stores plus kExpansionSlack (deflate
// cannot expand data more than 1032-fold), so that a small file never makes the reader allocate
// much more than its size.
constexpr std::uint64_t kReaderMaxChunkBytes = 64U << 20;
constexpr std::size_t kReaderMaxChunkCache = 2 * kReaderMaxChunkBytes;
constexpr std::uint64_t kMaxExpansion = 1100;
constexpr std::uint64_t kExpansionSlack = 1U << 20;
constexpr std::size_t kChunkCacheSlots = 12421;  // a prime, as HDF5 recommends
constexpr hsize_t kColumnBlock = 4096;           // /images/* values read at a time
constexpr std::size_t kMaxNameBlockBytes = 16U << 20;
constexpr std::array<std::uint8_t, 8> kSignature{0x89, 'H', 'D', 'F', '\r', '\n', 0x1A, '\n'};

// ---------------------------------------------------------------------------------------------
// HDF5 errors: never printed, collected from the error stack into exception messages.

void quiet_hdf5() noexcept { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); }

// HDF5 is asked, at start-up (before any use), not to close what is still open at exit: after a
// failed write (a full disk, a file size limit) HDF5 1.10 keeps the file half-closed, and its atexit
// clean-up then crashes in H5F__close_cb. Every file is closed explicitly here (finish(), the
// handles), and a failed output's temporary file is removed by AtomicFile, so nothing is lost.
[[maybe_unused]] const bool kNoHdf5Atexit = H5dont_atexit() >= 0;

// Called by H5Ewalk2 from C: must not throw.
herr_t collect_error(unsigned /*n*/, const H5E_error2_t* err, void* data) noexcept {
  try {
    auto* messages = static_cast<std::vector<std::string>*>(data);
    if (err != nullptr && err->desc != nullptr && err->desc[0] != '\0') {
      std::string msg = err->desc;
      if (std::find(messages->begin(), messages->end(), msg) == messages->end()) messages->push_back(std::move(msg));
    }
    return 0;
  } catch (...) {
    return -1;
  }
}

// The most specific messages of the current thread's HDF5 error stack, which is then cleared.
std::string hdf5_messages() {
  std::vector<std::string> messages;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, collect_error, &messages);
  H5Eclear2(H5E_DEFAULT);
  std::string out;
  for (std::size_t i = 0; i < messages.size() && i < 3; ++i) {
    if (i > 0) out += "; ";
    out += messages[i];
  }
  return out;
}

template <class E>
[[noreturn]] void fail_hdf5(const std::string& context) {
  const std::string detail = hdf5_messages();
  throw E(detail.empty() ? context : context + " (HDF5: " + detail + ")");
}

template <class E>
hid_t check_id(hid_t id, const std::string& context) {
  if (id < 0) fail_hdf5<E>(context);
  return id;
}

template <class E>
void check_status(herr_t status, const std::string& context) {
  if (status < 0) fail_hdf5<E>(context);
}

// ---------------------------------------------------------------------------------------------
// RAII for hid_t handles.

template <herr_t (*Close)(hid_t)>
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  ~Handle() { reset(); }
  Handle(Handle&& other) noexcept : id_(std::exchange(other.id_, H5I_INVALID_HID)) {}
  Handle& operator=(Handle&& other) noexcept {
    if (this != &other) {
      reset();
      id_ = std::exchange(other.id_, H5I_INVALID_HID);
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;

  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }
  // Closes quietly (destructors, error paths).
  void reset() noexcept {
    if (id_ >= 0) Close(id_);
    id_ = H5I_INVALID_HID;
  }
  // Closes and reports the status (the writer's finish() must see a failed flush).
  herr_t close() noexcept {
    const herr_t status = id_ >= 0 ? Close(id_) : 0;
    id_ = H5I_INVALID_HID;
    return status;
  }

 private:
  hid_t id_ = H5I_INVALID_HID;
};

using FileId = Handle<H5Fclose>;
using GroupId = Handle<H5Gclose>;
using DatasetId = Handle<H5Dclose>;
using AttributeId = Handle<H5Aclose>;
using SpaceId = Handle<H5Sclose>;
using TypeId = Handle<H5Tclose>;
using PlistId = Handle<H5Pclose>;

// Memory type of a Keypoint (formats/descriptor-set.md sec. 2), members matched by name.
TypeId keypoint_memory_type() {
  TypeId t(H5Tcreate(H5T_COMPOUND, sizeof(Keypoint)));
  if (!t || H5Tinsert(t.get(), "x", offsetof(Keypoint, x), H5T_NATIVE_FLOAT) < 0 ||
      H5Tinsert(t.get(), "y", offsetof(Keypoint, y), H5T_NATIVE_FLOAT) < 0 ||
      H5Tinsert(t.get(), "size", offsetof(Keypoint, size), H5T_NATIVE_FLOAT) < 0 ||
      H5Tinsert(t.get(), "angle", offsetof(Keypoint, angle), H5T_NATIVE_FLOAT) < 0 ||
      H5Tinsert(t.get(), "response", offsetof(Keypoint, response), H5T_NATIVE_FLOAT) < 0 ||
      H5Tinsert(t.get(), "octave", offsetof(Keypoint, octave), H5T_NATIVE_INT32) < 0)
    fail_hdf5<Error>("cannot build the HDF5 keypoint memory type");
  return t;
}

// File type of a Keypoint: packed little-endian {x, y, size, angle, response: f32; octave: i32}.
TypeId keypoint_file_type() {
  TypeId t(H5Tcreate(H5T_COMPOUND, 24));
  if (!t || H5Tinsert(t.get(), "x", 0, H5T_IEEE_F32LE) < 0 || H5Tinsert(t.get(), "y", 4, H5T_IEEE_F32LE) < 0 ||
      H5Tinsert(t.get(), "size", 8, H5T_IEEE_F32LE) < 0 || H5Tinsert(t.get(), "angle", 12, H5T_IEEE_F32LE) < 0 ||
      H5Tinsert(t.get(), "response", 16, H5T_IEEE_F32LE) < 0 || H5Tinsert(t.get(), "octave", 20, H5T_STD_I32LE) < 0)
    fail_hdf5<Error>("cannot build the HDF5 keypoint file type");
  return t;
}

// Variable-length UTF-8 string type (the /images/name file and memory type).
TypeId vlen_utf8_type() {
  TypeId t(H5Tcopy(H5T_C_S1));
  if (!t || H5Tset_size(t.get(), H5T_VARIABLE) < 0 || H5Tset_cset(t.get(), H5T_CSET_UTF8) < 0)
    fail_hdf5<Error>("cannot build the HDF5 string type");
  return t;
}

// File access properties. File locking stays at HDF5's default (best effort, and the
// HDF5_USE_FILE_LOCKING environment variable), so that other HDF5 code in the same process can open
// the same file: HDF5 refuses to open a file twice with different locking settings.
PlistId file_access_plist() {
  PlistId fapl(H5Pcreate(H5P_FILE_ACCESS));
  if (!fapl) fail_hdf5<Error>("cannot create HDF5 file access properties");
  return fapl;
}

// Data transfer properties with a type conversion buffer of `bytes` instead of HDF5's 1 MiB,
// which HDF5 allocates and clears on every H5Dread/H5Dwrite that converts (a variable-length name,
// a big-endian column): with the default, writing one name per record costs 2 MiB of memset.
PlistId transfer_plist(std::size_t bytes) {
  PlistId dxpl(H5Pcreate(H5P_DATASET_XFER));
  if (!dxpl || H5Pset_buffer(dxpl.get(), bytes, nullptr, nullptr) < 0)
    fail_hdf5<Error>("cannot create HDF5 transfer properties");
  return dxpl;
}
constexpr std::size_t kWriteConversionBuffer = 64U << 10;
constexpr std::size_t kReadConversionBuffer = 256U << 10;

// Rows of one chunk of a per-keypoint dataset with rows of `row_bytes` bytes.
hsize_t keypoint_chunk_rows(std::size_t row_bytes) {
  const std::size_t rows = kMaxChunkBytes / std::max<std::size_t>(1, row_bytes);
  return std::clamp<hsize_t>(rows, 1, kKeypointChunkRows);
}

// a * b, or kSaturated when that does not fit in 64 bits.
constexpr std::uint64_t kSaturated = ~std::uint64_t{0};
std::uint64_t saturating_product(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > kSaturated / a) return kSaturated;
  return a * b;
}

// ---------------------------------------------------------------------------------------------
// Superblock check: is an input that starts with the HDF5 signature complete?

std::uint64_t read_le(const std::uint8_t* p, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t i = n; i-- > 0;) v = (v << 8) | p[i];
  return v;
}

// What the superblock at the start of `head` says about the file's length.
struct SuperblockEof {
  bool complete = false;             // head holds the superblock up to its end-of-file address
  std::optional<std::uint64_t> eof;  // the end-of-file address, where it is known and meaningful
};

SuperblockEof superblock_eof(std::span<const std::uint8_t> head) {
  SuperblockEof out;
  if (head.size() < kSignature.size() + 2) return out;
  const std::uint8_t version = head[8];
  std::size_t offsets_size = 0, base_at = 0;
  if (version == 0 || version == 1) {
    if (head.size() < 14) return out;
    offsets_size = head[13];
    base_at = version == 0 ? 24 : 28;
  } else if (version == 2 || version == 3) {
    offsets_size = head[9];
    base_at = 12;
  } else {
    out.complete = true;  // an unknown superblock version: HDF5 itself decides
    return out;
  }
  if (offsets_size == 0 || offsets_size > 8) {
    out.complete = true;
    return out;
  }
  const std::size_t eof_at = base_at + 2 * offsets_size;
  if (head.size() < eof_at + offsets_size) return out;
  out.complete = true;
  const std::uint64_t base = read_le(head.data() + base_at, offsets_size);
  const std::uint64_t eof = read_le(head.data() + eof_at, offsets_size);
  const std::uint64_t undefined = offsets_size == 8 ? ~std::uint64_t{0} : (std::uint64_t{1} << (8 * offsets_size)) - 1;
  if (base == 0 && eof != undefined) out.eof = eof;
  return out;
}

// Throws TruncatedError if `head` (the first bytes of an input of `total` bytes, starting with the
// HDF5 signature) ends inside the superblock or the superblock declares a longer file.
void check_complete(std::span<const std::uint8_t> head, std::uint64_t total, const std::string& name) {
  const SuperblockEof sb = superblock_eof(head);
  if (!sb.complete)
    throw TruncatedError(name + ": truncated: HDF5 input ends after " + std::to_string(total) +
                         " bytes, inside its superblock");
  if (sb.eof && *sb.eof > total)
    throw TruncatedError(name + ": truncated: HDF5 input has " + std::to_string(total) +
                         " bytes, its superblock declares " + std::to_string(*sb.eof));
}

bool has_signature(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= kSignature.size() && std::equal(kSignature.begin(), kSignature.end(), bytes.begin());
}

// ---------------------------------------------------------------------------------------------
// The in-memory file behind "-". HDF5 1.10.8's H5Fget_file_image copies a version-2 superblock
// with a stale checksum (the copy does not open), so instead the core driver's own buffer is
// taken over when the file is closed, when everything has been written: no copy, no stale bytes.

struct CoreImage {
  void* live = nullptr;  // the core driver's buffer while the file is open
  std::size_t live_size = 0;
  void* closed = nullptr;  // the buffer handed back at close, now ours
  std::size_t closed_size = 0;

  CoreImage() = default;
  ~CoreImage() { std::free(closed); }
  CoreImage(const CoreImage&) = delete;
  CoreImage& operator=(const CoreImage&) = delete;

  static void* on_malloc(std::size_t size, H5FD_file_image_op_t /*op*/, void* udata) {
    auto* self = static_cast<CoreImage*>(udata);
    void* p = std::malloc(size == 0 ? 1 : size);
    if (p != nullptr) {
      self->live = p;
      self->live_size = size;
    }
    return p;
  }
  static void* on_memcpy(void* dest, const void* src, std::size_t size, H5FD_file_image_op_t /*op*/, void* /*udata*/) {
    return std::memcpy(dest, src, size);
  }
  static void* on_realloc(void* ptr, std::size_t size, H5FD_file_image_op_t /*op*/, void* udata) {
    auto* self = static_cast<CoreImage*>(udata);
    void* p = std::realloc(ptr, size == 0 ? 1 : size);
    if (p != nullptr && (ptr == self->live || ptr == nullptr)) {
      self->live = p;
      self->live_size = size;
    }
    return p;
  }
  // Property lists holding the callbacks share the one CoreImage, owned by the writer.
  static void* on_udata_copy(void* udata) { return udata; }
  static herr_t on_udata_free(void* /*udata*/) { return 0; }
  static herr_t on_free(void* ptr, H5FD_file_image_op_t op, void* udata) {
    auto* self = static_cast<CoreImage*>(udata);
    if (op == H5FD_FILE_IMAGE_OP_FILE_CLOSE && ptr != nullptr && ptr == self->live) {
      std::free(self->closed);
      self->closed = ptr;
      self->closed_size = self->live_size;
      self->live = nullptr;
      self->live_size = 0;
    } else {
      if (ptr == self->live) {
        self->live = nullptr;
        self->live_size = 0;
      }
      std::free(ptr);
    }
    return 0;
  }
};

// ---------------------------------------------------------------------------------------------
// Writer

class Hdf5Writer final : public DescriptorWriter {
 public:
  Hdf5Writer(const std::string& path, const Header& header)
      : DescriptorWriter(display_name(path, true)), header_(header), in_memory_(writes_in_place(path)) {
    quiet_hdf5();
    validate(header_, name_);
    PlistId fapl = file_access_plist();
    PlistId fcpl(check_id<IoError>(H5Pcreate(H5P_FILE_CREATE), name_ + ": cannot create HDF5 file properties"));
    check_status<IoError>(H5Pset_obj_track_times(fcpl.get(), false), name_ + ": cannot create HDF5 file properties");
    // The V18 format stores attributes larger than 64 KiB (a long history) densely; files stay
    // readable by HDF5 1.8 and later (h5py, h5dump).
    check_status<IoError>(H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18),
                          name_ + ": cannot set HDF5 format bounds");
    if (in_memory_) {
      // HDF5 cannot write to a pipe or a device: build the file in memory, written out by finish().
      sink_ = std::make_unique<ByteSink>(path);
      check_status<IoError>(H5Pset_fapl_core(fapl.get(), 16U << 20, false),
                            name_ + ": cannot set up an in-memory HDF5 file");
      core_ = std::make_unique<CoreImage>();
      H5FD_file_image_callbacks_t callbacks{&CoreImage::on_malloc,
                                            &CoreImage::on_memcpy,
                                            &CoreImage::on_realloc,
                                            &CoreImage::on_free,
                                            &CoreImage::on_udata_copy,
                                            &CoreImage::on_udata_free,
                                            core_.get()};
      check_status<IoError>(H5Pset_file_image_callbacks(fapl.get(), &callbacks),
                            name_ + ": cannot set up an in-memory HDF5 file");
      static std::atomic<unsigned long> counter{0};
      const std::string mem_name = "vpr-hdf5-stdout-" + std::to_string(counter++) + ".h5";
      file_ = FileId(check_id<IoError>(H5Fcreate(mem_name.c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()),
                                       name_ + ": cannot create an in-memory HDF5 file"));
    } else {
      atomic_ = std::make_unique<AtomicFile>(path);
      atomic_->close_fd();
      file_ = FileId(check_id<IoError>(H5Fcreate(atomic_->temp_path().c_str(), H5F_ACC_TRUNC, fcpl.get(), fapl.get()),
                                       name_ + ": cannot create HDF5 file " + atomic_->temp_path()));
    }
    write_root_attributes();
    create_datasets();
  }

  ~Hdf5Writer() override = default;  // handles close quietly, then the AtomicFile removes the file

  void write(const ImageRecord& record) override {
    quiet_hdf5();
    if (finished_) throw UsageError(name_ + ": write after finish");
    if (failed_) throw IoError(name_ + ": an earlier write to this HDF5 file failed");
    const std::string what = name_ + ": record " + std::to_string(images_) + " (id " + std::to_string(record.id) + ")";
    validate(record, header_, what);
    if (record.name.find('\0') != std::string::npos)
      throw FormatError(what + ": name: contains a NUL character, which HDF5 strings cannot hold");
    failed_ = true;  // until the record is complete: a half-appended record leaves the file unusable
    const hsize_t n = record.size();
    const hsize_t m = images_;
    const char* name_ptr = record.name.c_str();
    append(ds_id_, "/images/id", H5T_NATIVE_UINT64, m, 1, 0, 0, &record.id);
    append(ds_name_, "/images/name", name_type_.get(), m, 1, 0, 0, &name_ptr);
    append(width_, "/images/width", H5T_NATIVE_UINT32, m, 1, 0, 0, &record.width);
    append(height_, "/images/height", H5T_NATIVE_UINT32, m, 1, 0, 0, &record.height);
    const std::uint64_t end = rows_ + n;
    append(offset_, "/images/keypoint_offset", H5T_NATIVE_UINT64, m + 1, 1, 0, 0, &end);
    if (n > 0) {
      append(keypoints_, "/keypoints", keypoint_mem_type_.get(), rows_, n, 0, 0, record.keypoints.data());
      append(descriptors_, "/descriptors", H5T_NATIVE_UINT8, rows_, n, record.descriptors.row_bytes(),
             record.descriptors.stride_words() * 8, record.descriptors.data());
      if (!header_.cue_values.empty())
        append(cue_values_, "/cues/values", H5T_NATIVE_FLOAT, rows_, n, header_.cue_values.size(),
               header_.cue_values.size(), record.cue_values.data());
      if (header_.cue_bits > 0)
        append(cue_bits_, "/cues/bits", H5T_NATIVE_UINT8, rows_, n, record.cue_bits.row_bytes(),
               record.cue_bits.stride_words() * 8, record.cue_bits.data());
    }
    rows_ = end;
    ++images_;
    failed_ = false;
  }

  void finish() override {
    quiet_hdf5();
    if (finished_) throw UsageError(name_ + ": finish called twice");
    if (failed_) throw IoError(name_ + ": an earlier write to this HDF5 file failed");
    finished_ = true;
    failed_ = true;  // until the output is complete
    // The first failure's reason (e.g. "File too large") is kept: each later call clears the stack.
    std::string detail;
    auto keep = [&](herr_t status) {
      const int err = errno;
      if (status >= 0 || !detail.empty()) return;
      detail = hdf5_messages();  // clears the stack; its text repeats the system's reason at length
      if (err != 0) detail = std::strerror(err);
      if (detail.empty()) detail = "no reason given";
    };
    for (DatasetId* ds :
         {&ds_id_, &ds_name_, &width_, &height_, &offset_, &keypoints_, &descriptors_, &cue_values_, &cue_bits_})
      keep(ds->close());
    keep(cues_.close());
    keep(images_group_.close());
    if (!detail.empty()) throw IoError(name_ + ": cannot write the HDF5 datasets: " + detail);
    if (in_memory_) {
      check_status<IoError>(file_.close(), name_ + ": cannot complete the in-memory HDF5 file");
      const auto* image = static_cast<const std::uint8_t*>(core_->closed);
      const SuperblockEof sb =
          image != nullptr ? superblock_eof({image, std::min<std::size_t>(core_->closed_size, 128)}) : SuperblockEof{};
      if (!sb.eof || *sb.eof > core_->closed_size)
        throw IoError(name_ + ": the in-memory HDF5 file is incomplete (no end-of-file address in its superblock)");
      sink_->write(image, static_cast<std::size_t>(*sb.eof));
      sink_->commit();
    } else {
      check_status<IoError>(file_.close(), name_ + ": cannot write HDF5 file " + atomic_->temp_path());
      atomic_->commit();
    }
    failed_ = false;
  }

 private:
  void write_string_attribute(const char* attr, const std::string& value) {
    TypeId type(check_id<IoError>(H5Tcopy(H5T_C_S1), name_ + ": cannot create attribute " + attr));
    const std::string stored = value.empty() ? std::string(1, '\0') : value;
    check_status<IoError>(H5Tset_size(type.get(), stored.size()), name_ + ": cannot create attribute " + attr);
    check_status<IoError>(H5Tset_strpad(type.get(), H5T_STR_NULLPAD), name_ + ": cannot create attribute " + attr);
    check_status<IoError>(H5Tset_cset(type.get(), H5T_CSET_UTF8), name_ + ": cannot create attribute " + attr);
    write_attribute(attr, type.get(), type.get(), stored.data());
  }

  void write_attribute(const char* attr, hid_t file_type, hid_t mem_type, const void* value) {
    const std::string context = name_ + ": cannot write attribute " + attr;
    SpaceId space(check_id<IoError>(H5Screate(H5S_SCALAR), context));
    AttributeId a(
        check_id<IoError>(H5Acreate2(file_.get(), attr, file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT), context));
    check_status<IoError>(H5Awrite(a.get(), mem_type, value), context);
    check_status<IoError>(a.close(), context);
  }

  void write_root_attributes() {
    write_string_attribute("vpr_format", kFormatTag);
    const std::uint16_t major = kDescriptorSetVersion.major, minor = kDescriptorSetVersion.minor;
    write_attribute("version_major", H5T_STD_U16LE, H5T_NATIVE_UINT16, &major);
    write_attribute("version_minor", H5T_STD_U16LE, H5T_NATIVE_UINT16, &minor);
    write_string_attribute("header", to_json(header_).dump());
    write_string_attribute("descriptor_type", header_.descriptor);
    const std::uint32_t bits = header_.descriptor_bits;
    write_attribute("descriptor_bits", H5T_STD_U32LE, H5T_NATIVE_UINT32, &bits);
  }

  // An empty dataset with an unlimited first dimension: rank 1 if cols == 0, else rows x cols.
  DatasetId create(hid_t loc, const char* path, hid_t file_type, hsize_t cols, hsize_t chunk_rows, bool shuffle) {
    const std::string context = name_ + ": cannot create dataset " + path;
    const int rank = cols == 0 ? 1 : 2;
    const hsize_t dims[2] = {0, cols};
    const hsize_t maxdims[2] = {H5S_UNLIMITED, cols};
    const hsize_t chunk[2] = {chunk_rows, cols};
    SpaceId space(check_id<IoError>(H5Screate_simple(rank, dims, maxdims), context));
    PlistId dcpl(check_id<IoError>(H5Pcreate(H5P_DATASET_CREATE), context));
    check_status<IoError>(H5Pset_chunk(dcpl.get(), rank, chunk), context);
    // No timestamps in object headers: the same set gives byte-identical files.
    check_status<IoError>(H5Pset_obj_track_times(dcpl.get(), false), context);
    if (shuffle) check_status<IoError>(H5Pset_shuffle(dcpl.get()), context);
    check_status<IoError>(H5Pset_deflate(dcpl.get(), 1), context);
    PlistId dapl(check_id<IoError>(H5Pcreate(H5P_DATASET_ACCESS), context));
    check_status<IoError>(H5Pset_chunk_cache(dapl.get(), kChunkCacheSlots, kWriterChunkCache, 1.0), context);
    return DatasetId(
        check_id<IoError>(H5Dcreate2(loc, path, file_type, space.get(), H5P_DEFAULT, dcpl.get(), dapl.get()), context));
  }

  GroupId create_group(const char* group) {
    const std::string context = name_ + ": cannot create group /" + group;
    PlistId gcpl(check_id<IoError>(H5Pcreate(H5P_GROUP_CREATE), context));
    check_status<IoError>(H5Pset_obj_track_times(gcpl.get(), false), context);
    return GroupId(check_id<IoError>(H5Gcreate2(file_.get(), group, H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), context));
  }

  void create_datasets() {
    images_group_ = create_group("images");
    const hid_t g = images_group_.get();
    ds_id_ = create(g, "id", H5T_STD_U64LE, 0, kImageChunkRows, false);
    name_type_ = vlen_utf8_type();
    ds_name_ = create(g, "name", name_type_.get(), 0, kImageChunkRows, false);
    width_ = create(g, "width", H5T_STD_U32LE, 0, kImageChunkRows, false);
    height_ = create(g, "height", H5T_STD_U32LE, 0, kImageChunkRows, false);
    offset_ = create(g, "keypoint_offset", H5T_STD_U64LE, 0, kImageChunkRows, false);
    const std::uint64_t zero = 0;
    append(offset_, "/images/keypoint_offset", H5T_NATIVE_UINT64, 0, 1, 0, 0, &zero);

    keypoint_mem_type_ = keypoint_memory_type();
    TypeId kp_file = keypoint_file_type();
    keypoints_ = create(file_.get(), "keypoints", kp_file.get(), 0, keypoint_chunk_rows(24), true);
    const std::size_t desc_bytes = bytes_for(header_.descriptor_bits);
    descriptors_ = create(file_.get(), "descriptors", H5T_STD_U8LE, desc_bytes, keypoint_chunk_rows(desc_bytes), false);
    if (!header_.cue_values.empty() || header_.cue_bits > 0) cues_ = create_group("cues");
    if (!header_.cue_values.empty()) {
      const std::size_t c = header_.cue_values.size();
      cue_values_ = create(cues_.get(), "values", H5T_IEEE_F32LE, c, keypoint_chunk_rows(4 * c), true);
    }
    if (header_.cue_bits > 0) {
      const std::size_t cue_bytes = bytes_for(header_.cue_bits);
      cue_bits_ = create(cues_.get(), "bits", H5T_STD_U8LE, cue_bytes, keypoint_chunk_rows(cue_bytes), false);
    }
  }

  // Appends rows [at, at + n) to `ds` (rank 1 if cols == 0, else rows x cols) from `data`, whose
  // rows are mem_cols elements apart (mem_cols >= cols; the first cols of each are written).
  void append(DatasetId& ds, const char* path, hid_t mem_type, hsize_t at, hsize_t n, hsize_t cols, hsize_t mem_cols,
              const void* data) {
    const std::string context = name_ + ": cannot write dataset " + path;
    const int rank = cols == 0 ? 1 : 2;
    const hsize_t size[2] = {at + n, cols};
    check_status<IoError>(H5Dset_extent(ds.get(), size), context);
    SpaceId file_space(check_id<IoError>(H5Dget_space(ds.get()), context));
    const hsize_t start[2] = {at, 0};
    const hsize_t count[2] = {n, cols};
    check_status<IoError>(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
                          context);
    const hsize_t mem_dims[2] = {n, mem_cols};
    SpaceId mem_space(check_id<IoError>(H5Screate_simple(rank, mem_dims, nullptr), context));
    if (rank == 2 && mem_cols != cols) {
      const hsize_t zero[2] = {0, 0};
      check_status<IoError>(H5Sselect_hyperslab(mem_space.get(), H5S_SELECT_SET, zero, nullptr, count, nullptr),
                            context);
    }
    check_status<IoError>(H5Dwrite(ds.get(), mem_type, mem_space.get(), file_space.get(), dxpl_.get(), data), context);
  }

  // Declared first: destroyed last, after every HDF5 handle has closed the temporary file or
  // handed back the in-memory image.
  std::unique_ptr<AtomicFile> atomic_;
  std::unique_ptr<ByteSink> sink_;  // stdout, a device or a FIFO (in_memory_)
  std::unique_ptr<CoreImage> core_;
  Header header_;
  bool in_memory_ = false;  // "-", a device or a FIFO: built in memory, written by finish()
  bool finished_ = false;
  bool failed_ = false;
  std::uint64_t images_ = 0;
  std::uint64_t rows_ = 0;
  PlistId dxpl_ = transfer_plist(kWriteConversionBuffer);
  FileId file_;
  GroupId images_group_, cues_;
  TypeId name_type_, keypoint_mem_type_;
  DatasetId ds_id_, ds_name_, width_, height_, offset_, keypoints_, descriptors_, cue_values_, cue_bits_;
};

// ---------------------------------------------------------------------------------------------
// Reader

// Where a dataspace is a simple (non-scalar, non-null) extent, its dimensions.
std::optional<std::vector<hsize_t>> simple_dims(hid_t space) {
  if (H5Sget_simple_extent_type(space) != H5S_SIMPLE) return std::nullopt;
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0) return std::nullopt;
  std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
  if (rank > 0 && H5Sget_simple_extent_dims(space, dims.data(), nullptr) < 0) return std::nullopt;
  return dims;
}

std::string dims_string(const std::vector<hsize_t>& dims) {
  std::string s = "(";
  for (std::size_t i = 0; i < dims.size(); ++i) s += (i ? ", " : "") + std::to_string(dims[i]);
  return s + (dims.size() == 1 ? ",)" : ")");
}

std::string class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER:
      return "integer";
    case H5T_FLOAT:
      return "float";
    case H5T_STRING:
      return "string";
    case H5T_BITFIELD:
      return "bitfield";
    case H5T_OPAQUE:
      return "opaque";
    case H5T_COMPOUND:
      return "compound";
    case H5T_REFERENCE:
      return "reference";
    case H5T_ENUM:
      return "enum";
    case H5T_VLEN:
      return "variable-length sequence";
    case H5T_ARRAY:
      return "array";
    default:
      return "unknown";
  }
}

// Strips the padding of a fixed-length string value.
std::string unpad(const char* data, std::size_t size, H5T_str_t pad) {
  std::string s(data, size);
  if (pad == H5T_STR_SPACEPAD) {
    const auto end = s.find_last_not_of(' ');
    s.erase(end == std::string::npos ? 0 : end + 1);
  } else {
    const auto nul = s.find('\0');
    if (nul != std::string::npos) s.erase(nul);
  }
  return s;
}

// Frees the variable-length strings HDF5 allocated for a read.
class VlenBuffer {
 public:
  VlenBuffer(hid_t mem_type, hid_t mem_space, std::size_t n) : type_(mem_type), space_(mem_space), ptrs_(n, nullptr) {}
  ~VlenBuffer() { H5Dvlen_reclaim(type_, space_, H5P_DEFAULT, ptrs_.data()); }
  VlenBuffer(const VlenBuffer&) = delete;
  VlenBuffer& operator=(const VlenBuffer&) = delete;
  char** data() { return ptrs_.data(); }
  std::string at(std::size_t i) const { return ptrs_[i] != nullptr ? std::string(ptrs_[i]) : std::string(); }

 private:
  hid_t type_, space_;
  std::vector<char*> ptrs_;
};

// Memory type for reading a string of file type `file_type`: the same kind (variable or fixed
// length) and character set, so that HDF5 converts nothing.
TypeId string_memory_type(hid_t file_type) {
  TypeId t(H5Tcopy(H5T_C_S1));
  const htri_t vlen = H5Tis_variable_str(file_type);
  const H5T_cset_t cset = H5Tget_cset(file_type);
  if (!t || vlen < 0 || cset < 0) return TypeId();
  if (vlen > 0) {
    if (H5Tset_size(t.get(), H5T_VARIABLE) < 0 || H5Tset_cset(t.get(), cset) < 0) return TypeId();
  } else {
    const H5T_str_t pad = H5Tget_strpad(file_type);
    if (H5Tset_size(t.get(), H5Tget_size(file_type)) < 0 || H5Tset_cset(t.get(), cset) < 0 || pad < 0 ||
        H5Tset_strpad(t.get(), pad) < 0)
      return TypeId();
  }
  return t;
}

// A 1-D integer dataset (/images/id, width, height, keypoint_offset) read in blocks, converted to
// u64 with a range check.
class IntColumn {
 public:
  IntColumn() = default;
  IntColumn(DatasetId ds, std::string label, std::string file, hsize_t size, bool is_signed, std::uint64_t max)
      : ds_(std::move(ds)),
        label_(std::move(label)),
        file_(std::move(file)),
        size_(size),
        signed_(is_signed),
        max_(max) {}

  hsize_t size() const { return size_; }

  std::uint64_t at(hsize_t i) {
    if (i < start_ || i >= start_ + values_.size()) {
      values_ = read(i, std::min<hsize_t>(kColumnBlock, size_ - i));
      start_ = i;
    }
    return values_[static_cast<std::size_t>(i - start_)];
  }
  // One value, leaving the block alone (for checks at open time).
  std::uint64_t read_one(hsize_t i) { return read(i, 1)[0]; }

 private:
  std::vector<std::uint64_t> read(hsize_t first, hsize_t n) {
    const std::string where =
        file_ + ": " + label_ + "[" + std::to_string(first) + ".." + std::to_string(first + n) + "): cannot read";
    SpaceId file_space(check_id<FormatError>(H5Dget_space(ds_.get()), where));
    const hsize_t start[1] = {first}, count[1] = {n};
    check_status<FormatError>(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
                              where);
    SpaceId mem_space(check_id<FormatError>(H5Screate_simple(1, count, nullptr), where));
    std::vector<std::uint64_t> values(static_cast<std::size_t>(n), 0);
    // Signed values are read as int64 (same storage) and checked for negatives below.
    const hid_t mem_type = signed_ ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64;
    check_status<FormatError>(
        H5Dread(ds_.get(), mem_type, mem_space.get(), file_space.get(), dxpl_.get(), values.data()), where);
    for (std::size_t k = 0; k < values.size(); ++k) {
      const std::uint64_t v = values[k];
      const bool negative = signed_ && static_cast<std::int64_t>(v) < 0;
      if (negative || v > max_)
        throw FormatError(file_ + ": " + label_ + "[" + std::to_string(first + k) + "]: value " +
                          (negative ? std::to_string(static_cast<std::int64_t>(v)) : std::to_string(v)) +
                          " is out of range (0.." + std::to_string(max_) + ")");
    }
    return values;
  }

  DatasetId ds_;
  PlistId dxpl_ = transfer_plist(kReadConversionBuffer);
  std::string label_, file_;
  hsize_t size_ = 0;
  bool signed_ = false;
  std::uint64_t max_ = 0;
  std::vector<std::uint64_t> values_;
  hsize_t start_ = 0;
};

// /images/name, variable or fixed length, read in blocks.
class NameColumn {
 public:
  NameColumn() = default;
  NameColumn(DatasetId ds, TypeId mem_type, std::string file, hsize_t size)
      : ds_(std::move(ds)), mem_type_(std::move(mem_type)), file_(std::move(file)), size_(size) {
    vlen_ = H5Tis_variable_str(mem_type_.get()) > 0;
    if (!vlen_) {
      fixed_size_ = H5Tget_size(mem_type_.get());
      pad_ = H5Tget_strpad(mem_type_.get());
    }
    block_ = vlen_ ? kColumnBlock
                   : std::clamp<hsize_t>(kMaxNameBlockBytes / std::max<std::size_t>(1, fixed_size_), 1, kColumnBlock);
  }

  std::string at(hsize_t i) {
    if (i < start_ || i >= start_ + names_.size()) load(i, std::min<hsize_t>(block_, size_ - i));
    return names_[static_cast<std::size_t>(i - start_)];
  }

 private:
  void load(hsize_t first, hsize_t n) {
    const std::string where =
        file_ + ": /images/name[" + std::to_string(first) + ".." + std::to_string(first + n) + "): cannot read";
    SpaceId file_space(check_id<FormatError>(H5Dget_space(ds_.get()), where));
    const hsize_t start[1] = {first}, count[1] = {n};
    check_status<FormatError>(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
                              where);
    SpaceId mem_space(check_id<FormatError>(H5Screate_simple(1, count, nullptr), where));
    names_.clear();
    const auto count_n = static_cast<std::size_t>(n);
    if (vlen_) {
      VlenBuffer buf(mem_type_.get(), mem_space.get(), count_n);
      check_status<FormatError>(
          H5Dread(ds_.get(), mem_type_.get(), mem_space.get(), file_space.get(), dxpl_.get(), buf.data()), where);
      for (std::size_t k = 0; k < count_n; ++k) names_.push_back(buf.at(k));
    } else {
      std::vector<char> buf(count_n * fixed_size_);
      check_status<FormatError>(
          H5Dread(ds_.get(), mem_type_.get(), mem_space.get(), file_space.get(), dxpl_.get(), buf.data()), where);
      for (std::size_t k = 0; k < count_n; ++k)
        names_.push_back(unpad(buf.data() + k * fixed_size_, fixed_size_, pad_));
    }
    start_ = first;
  }

  DatasetId ds_;
  TypeId mem_type_;
  PlistId dxpl_ = transfer_plist(kReadConversionBuffer);
  std::string file_;
  hsize_t size_ = 0;
  bool vlen_ = false;
  std::size_t fixed_size_ = 0;
  H5T_str_t pad_ = H5T_STR_NULLTERM;
  hsize_t block_ = 1;
  std::vector<std::string> names_;
  hsize_t start_ = 0;
};

// A read-only in-memory HDF5 file over bytes the reader owns, without copies. This is what
// H5LTopen_file_image(..., H5LT_FILE_IMAGE_DONT_COPY | H5LT_FILE_IMAGE_DONT_RELEASE) does, done
// here because that call leaks its 72-byte bookkeeping per file in HDF5 1.10.8 (and without
// DONT_COPY, HDF5 holds up to three copies of the image while opening it).
struct BorrowedImage {
  void* data = nullptr;
  std::size_t size = 0;

  // Every buffer HDF5 asks for (property list set/copy/get, file open) is the one image.
  static void* on_malloc(std::size_t size, H5FD_file_image_op_t /*op*/, void* udata) {
    auto* self = static_cast<BorrowedImage*>(udata);
    return size == self->size ? self->data : nullptr;
  }
  static void* on_memcpy(void* dest, const void* src, std::size_t size, H5FD_file_image_op_t /*op*/, void* udata) {
    auto* self = static_cast<BorrowedImage*>(udata);
    if (dest == src) return dest;            // the image onto itself: nothing to do
    if (dest == self->data) return nullptr;  // never overwrite the image
    return std::memcpy(dest, src, size);
  }
  static void* on_realloc(void* /*ptr*/, std::size_t /*size*/, H5FD_file_image_op_t /*op*/, void* /*udata*/) {
    return nullptr;  // a read-only file never grows
  }
  static herr_t on_free(void* /*ptr*/, H5FD_file_image_op_t /*op*/, void* /*udata*/) { return 0; }
  static void* on_udata_copy(void* udata) { return udata; }
  static herr_t on_udata_free(void* /*udata*/) { return 0; }

  // Opens the image read-only; returns a negative id on failure (the HDF5 error stack says why).
  hid_t open() {
    PlistId fapl(H5Pcreate(H5P_FILE_ACCESS));
    if (!fapl || H5Pset_fapl_core(fapl.get(), 64U << 10, false) < 0) return H5I_INVALID_HID;
    H5FD_file_image_callbacks_t callbacks{&on_malloc,     &on_memcpy,     &on_realloc, &on_free,
                                          &on_udata_copy, &on_udata_free, this};
    if (H5Pset_file_image_callbacks(fapl.get(), &callbacks) < 0 || H5Pset_file_image(fapl.get(), data, size) < 0)
      return H5I_INVALID_HID;
    // HDF5 takes files of the same name for the same file: every image gets its own.
    static std::atomic<unsigned long> counter{0};
    const std::string name = "vpr-hdf5-image-" + std::to_string(counter++) + ".h5";
    return H5Fopen(name.c_str(), H5F_ACC_RDONLY, fapl.get());
  }
};

struct FromImage {};

class Hdf5Reader final : public DescriptorReader {
 public:
  // A file on disk, read in place.
  Hdf5Reader(const std::string& path, const std::string& name) : DescriptorReader(name) {
    quiet_hdf5();
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) throw IoError(name_ + ": cannot open: " + std::strerror(errno));
    if (!S_ISREG(st.st_mode))
      throw IoError(name_ + ": HDF5 input must be a regular file or come on stdin (HDF5 cannot read a pipe in place)");
    {
      std::ifstream in(path, std::ios::binary);
      if (!in) throw IoError(name_ + ": cannot open: " + std::strerror(errno));
      std::array<char, 128> head{};
      in.read(head.data(), head.size());
      const auto got = static_cast<std::size_t>(in.gcount());
      const std::span<const std::uint8_t> bytes(reinterpret_cast<const std::uint8_t*>(head.data()), got);
      if (has_signature(bytes)) check_complete(bytes, static_cast<std::uint64_t>(st.st_size), name_);
    }
    path_ = path;
    open_checked();
  }

  // A whole file in memory (from a pipe). The bytes stay owned by this reader: HDF5 reads them
  // without copying.
  Hdf5Reader(FromImage, std::vector<std::uint8_t> image, const std::string& name)
      : DescriptorReader(name), image_(std::move(image)) {
    quiet_hdf5();
    if (image_.empty()) throw TruncatedError(name_ + ": truncated: empty HDF5 input");
    if (!has_signature(image_)) {
      if (image_.size() < kSignature.size() && std::equal(image_.begin(), image_.end(), kSignature.begin()))
        throw TruncatedError(name_ + ": truncated: HDF5 input ends after " + std::to_string(image_.size()) + " bytes");
      throw FormatError(name_ + ": not an HDF5 file (the HDF5 signature is missing)");
    }
    check_complete(image_, image_.size(), name_);
    borrowed_.data = image_.data();
    borrowed_.size = image_.size();
    open_checked();
  }

  ~Hdf5Reader() override = default;

  const Header& header() const override { return header_; }
  Encoding encoding() const override { return Encoding::hdf5; }
  FormatVersion version() const override { return version_; }
  std::optional<std::uint64_t> image_count() const override { return images_; }

  bool next(ImageRecord& out) override {
    quiet_hdf5();
    if (next_ >= images_) return false;
    const hsize_t i = next_;
    const std::uint64_t begin = row_;
    const std::uint64_t end = offsets_.at(i + 1);
    const std::string offset_field =
        name_ + ": /images/keypoint_offset[" + std::to_string(i + 1) + "] (end of record " + std::to_string(i) + "): ";
    if (end < begin)
      throw FormatError(offset_field + "offset " + std::to_string(end) + " is less than the previous offset " +
                        std::to_string(begin) + " (offsets must not decrease)");
    if (end > rows_)
      throw FormatError(offset_field + "offset " + std::to_string(end) + " is past the " + std::to_string(rows_) +
                        " keypoint rows");
    const std::uint64_t n = end - begin;
    out.id = ids_.at(i);
    const std::string what = name_ + ": record " + std::to_string(i) + " (id " + std::to_string(out.id) + ")";
    if (n > std::numeric_limits<std::uint32_t>::max())
      throw FormatError(what + ": " + std::to_string(n) + " keypoints exceed the model's limit of 2^32-1 per image");
    const auto count = static_cast<std::size_t>(n);
    out.name = names_.at(i);
    out.width = static_cast<std::uint32_t>(widths_.at(i));
    out.height = static_cast<std::uint32_t>(heights_.at(i));

    out.keypoints.resize(count);
    read_rows(keypoints_, "/keypoints", what, keypoint_mem_type_.get(), begin, n, 0, 0, out.keypoints.data());

    read_bits(descriptors_, "/descriptors", what, descriptors_type_, header_.descriptor_bits, begin, n,
              out.descriptors);
    out.cue_values.resize(count * header_.cue_values.size());
    if (!header_.cue_values.empty())
      read_rows(cue_values_, "/cues/values", what, H5T_NATIVE_FLOAT, begin, n, header_.cue_values.size(),
                header_.cue_values.size(), out.cue_values.data());
    if (header_.cue_bits > 0)
      read_bits(cue_bits_, "/cues/bits", what, cue_bits_type_, header_.cue_bits, begin, n, out.cue_bits);
    else
      out.cue_bits = BitMatrix(0);
    validate(out, header_, what);
    row_ = end;
    ++next_;
    return true;
  }

 private:
  // Opens the file (path_, or the image if path_ is empty) and checks its contents.
  void open_file() {
    const hid_t fid =
        path_.empty() ? borrowed_.open() : H5Fopen(path_.c_str(), H5F_ACC_RDONLY, file_access_plist().get());
    if (fid < 0) open_failed();
    file_ = FileId(fid);
    open_contents();
  }

  // HDF5 1.10 trusts much of what it reads: malformed object headers, B-tree nodes and heap IDs of
  // variable-length strings make it read through wild pointers (formats/descriptor-set-hdf5.md,
  // "Malformed files"). So everything that walks the file's structure (opening it, every object,
  // attribute and chunk index, and every /images/* value, the names' heap objects included) runs
  // first in a child process; a child that crashes makes the file a FormatError instead of a crash
  // of the program. The child's clean errors are left for this process to meet again.
  void open_checked() {
    constexpr int kFine = 0, kCleanError = 3, kOtherError = 4;
    const pid_t pid = ::fork();
    if (pid < 0) throw IoError(name_ + ": cannot start the process that checks the HDF5 file: " + std::strerror(errno));
    if (pid == 0) {
      // A crash here is the answer, not an event: no handler of the program's (a test framework's,
      // a sanitizer's) reports it, and no core file is written.
      for (const int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) std::signal(sig, SIG_DFL);
      // Under a sanitizer (the fuzz build), its report ends the child as a crash would, without the
      // harness's death callback (libFuzzer would save the input as a finding of its own).
      if (&__sanitizer_set_death_callback != nullptr) __sanitizer_set_death_callback(nullptr);
      const rlimit no_core{0, 0};
      ::setrlimit(RLIMIT_CORE, &no_core);
      int code = kFine;
      try {
        open_file();
        for (hsize_t i = 0; i < images_; ++i) {
          names_.at(i);
          ids_.at(i);
          widths_.at(i);
          heights_.at(i);
          offsets_.at(i + 1);
        }
      } catch (const Error&) {
        code = kCleanError;
      } catch (...) {
        code = kOtherError;
      }
      ::_exit(code);
    }
    int status = 0;
    bool known = true;
    while (::waitpid(pid, &status, 0) < 0) {
      if (errno == EINTR) continue;
      if (errno == ECHILD) {  // SIGCHLD ignored by the program: the child's status is gone
        known = false;
        break;
      }
      throw IoError(name_ + ": cannot wait for the process that checks the HDF5 file: " + std::strerror(errno));
    }
    if (known && !(WIFEXITED(status) && (WEXITSTATUS(status) == kFine || WEXITSTATUS(status) == kCleanError))) {
      const std::string how = WIFSIGNALED(status)
                                  ? "signal " + std::to_string(WTERMSIG(status)) + ", " + strsignal(WTERMSIG(status))
                                  : "exit status " + std::to_string(WEXITSTATUS(status));
      throw FormatError(name_ + ": malformed HDF5 file: the HDF5 library crashed (" + how +
                        ") reading its structure; the file is damaged or was not written by an HDF5 writer");
    }
    open_file();
  }

  [[noreturn]] void open_failed() {
    const std::string detail = hdf5_messages();
    if (detail.find("truncated") != std::string::npos)
      throw TruncatedError(name_ + ": truncated: HDF5 file is incomplete (HDF5: " + detail + ")");
    throw FormatError(name_ + ": not a readable HDF5 file" + (detail.empty() ? "" : " (HDF5: " + detail + ")"));
  }

  [[noreturn]] void bad(const std::string& object, const std::string& msg) const {
    throw FormatError(name_ + ": " + object + ": " + msg);
  }

  // ----- attributes

  AttributeId open_attribute(const char* attr) {
    const htri_t exists = H5Aexists(file_.get(), attr);
    if (exists < 0) fail_hdf5<FormatError>(name_ + ": attribute '" + std::string(attr) + "': cannot read");
    if (exists == 0) bad(std::string("attribute '") + attr + "'", "missing");
    return AttributeId(check_id<FormatError>(H5Aopen(file_.get(), attr, H5P_DEFAULT),
                                             name_ + ": attribute '" + std::string(attr) + "': cannot open"));
  }

  // Checks that an attribute holds one value (scalar, or a 1-element array as numpy writes).
  void require_single(hid_t attr, const std::string& label) {
    SpaceId space(check_id<FormatError>(H5Aget_space(attr), name_ + ": " + label + ": cannot read"));
    const H5S_class_t cls = H5Sget_simple_extent_type(space.get());
    if (cls == H5S_SCALAR) return;
    const hssize_t points = H5Sget_simple_extent_npoints(space.get());
    if (cls != H5S_SIMPLE || points != 1)
      bad(label, "expected a single value, found " + std::to_string(std::max<hssize_t>(points, 0)) + " values");
  }

  std::string read_string_attribute(const char* attr) {
    const std::string label = std::string("attribute '") + attr + "'";
    AttributeId a = open_attribute(attr);
    require_single(a.get(), label);
    TypeId type(check_id<FormatError>(H5Aget_type(a.get()), name_ + ": " + label + ": cannot read"));
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_STRING) bad(label, "expected a string, found " + class_name(cls));
    TypeId mem = string_memory_type(type.get());
    if (!mem) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read");
    if (H5Tis_variable_str(mem.get()) > 0) {
      SpaceId scalar(check_id<FormatError>(H5Screate(H5S_SCALAR), name_ + ": " + label + ": cannot read"));
      VlenBuffer buf(mem.get(), scalar.get(), 1);
      check_status<FormatError>(H5Aread(a.get(), mem.get(), buf.data()), name_ + ": " + label + ": cannot read");
      return buf.at(0);
    }
    const std::size_t size = H5Tget_size(mem.get());
    std::vector<char> buf(size);
    check_status<FormatError>(H5Aread(a.get(), mem.get(), buf.data()), name_ + ": " + label + ": cannot read");
    return unpad(buf.data(), size, H5Tget_strpad(mem.get()));
  }

  std::uint64_t read_uint_attribute(const char* attr, std::uint64_t max) {
    const std::string label = std::string("attribute '") + attr + "'";
    AttributeId a = open_attribute(attr);
    require_single(a.get(), label);
    TypeId type(check_id<FormatError>(H5Aget_type(a.get()), name_ + ": " + label + ": cannot read"));
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_INTEGER) bad(label, "expected an unsigned integer, found " + class_name(cls));
    const bool is_signed = H5Tget_sign(type.get()) == H5T_SGN_2;
    std::uint64_t value = 0;
    check_status<FormatError>(H5Aread(a.get(), is_signed ? H5T_NATIVE_INT64 : H5T_NATIVE_UINT64, &value),
                              name_ + ": " + label + ": cannot read");
    if ((is_signed && static_cast<std::int64_t>(value) < 0) || value > max)
      bad(label, "value " + (is_signed ? std::to_string(static_cast<std::int64_t>(value)) : std::to_string(value)) +
                     " is out of range (0.." + std::to_string(max) + ")");
    return value;
  }

  // ----- datasets

  // Whether the object at `path` exists, through links that stay in this file: hard links, and soft
  // links (paths in this file) whose targets pass the same check, at most kMaxSoftLinks of them (HDF5's
  // own limit). An external or user-defined link names another file (or a plugin): refused before
  // HDF5 opens anything through it, as external storage is (formats/descriptor-set-hdf5.md, "What a
  // reader accepts of the storage").
  bool exists(const std::string& path) {
    int soft_links = 0;
    return exists_in_file(path, soft_links);
  }

  static constexpr int kMaxSoftLinks = 16;

  bool exists_in_file(const std::string& path, int& soft_links) {
    // The components, without empty ones and '.': HDF5 reads "a//b" and "a/./b" as "a/b".
    std::vector<std::string> parts;
    for (std::size_t at = 0; at <= path.size();) {
      const std::size_t slash = std::min(path.find('/', at), path.size());
      const std::string part = path.substr(at, slash - at);
      if (!part.empty() && part != ".") parts.push_back(part);
      at = slash + 1;
    }
    // Every component must exist before H5Lexists may be asked about the next one.
    std::string prefix;
    for (const std::string& part : parts) {
      const std::string parent = prefix;
      prefix += (prefix.empty() ? "" : "/") + part;
      const std::string label = "/" + prefix;
      const htri_t e = H5Lexists(file_.get(), prefix.c_str(), H5P_DEFAULT);
      if (e < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot look up");
      if (e == 0) return false;
      H5L_info_t info{};
      if (H5Lget_info(file_.get(), prefix.c_str(), &info, H5P_DEFAULT) < 0)
        fail_hdf5<FormatError>(name_ + ": " + label + ": cannot look up");
      if (info.type == H5L_TYPE_HARD) continue;
      // Two NULs past the value, so that a malformed one cannot lead a string read past the buffer.
      std::string value(info.u.val_size + 2, '\0');
      if (H5Lget_val(file_.get(), prefix.c_str(), value.data(), info.u.val_size, H5P_DEFAULT) < 0)
        fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read the link");
      if (info.type == H5L_TYPE_EXTERNAL) {
        const char* file = nullptr;
        const char* object = nullptr;
        unsigned flags = 0;
        const bool unpacked = H5Lunpack_elink_val(value.data(), info.u.val_size, &flags, &file, &object) >= 0;
        bad(label,
            "an external link" +
                (unpacked ? " to '" + printable(file) + "', object '" + printable(object) + "'" : std::string()) +
                ": data outside the file is refused");
      }
      if (info.type != H5L_TYPE_SOFT) bad(label, "a user-defined link: data outside the file is refused");
      if (++soft_links > kMaxSoftLinks)
        bad(label, "more than " + std::to_string(kMaxSoftLinks) + " soft links to follow");
      const std::string target(value.c_str());  // NUL-terminated in the link
      // A relative target is a path from the group that holds the link.
      if (!exists_in_file(target.starts_with('/') ? target : parent + "/" + target, soft_links)) return false;
    }
    return true;
  }

  // Opens a dataset with a chunk cache large enough to read it front to back without reading a
  // chunk twice.
  DatasetId open_dataset(const std::string& path) {
    const std::string label = "/" + path;
    if (!exists(path)) bad("dataset " + label, "missing");
    std::size_t cache = kReaderMinChunkCache;
    {
      const hid_t id = H5Dopen2(file_.get(), path.c_str(), H5P_DEFAULT);
      if (id < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": not a readable dataset");
      DatasetId probe(id);
      PlistId dcpl(check_id<FormatError>(H5Dget_create_plist(probe.get()), name_ + ": " + label + ": cannot read"));
      TypeId type(check_id<FormatError>(H5Dget_type(probe.get()), name_ + ": " + label + ": cannot read"));
      const std::uint64_t element = H5Tget_size(type.get());
      if (element == 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read its type");
      check_filters(dcpl.get(), label);
      // The data lives in this file: no external raw data files, no virtual datasets (both name
      // other files, which a reader of this file has no business opening).
      const H5D_layout_t layout = H5Pget_layout(dcpl.get());
      if (layout != H5D_COMPACT && layout != H5D_CONTIGUOUS && layout != H5D_CHUNKED)
        bad(label, "not stored in the file itself (a virtual dataset or an unknown layout)");
      if (H5Pget_external_count(dcpl.get()) != 0) bad(label, "stored in external files");
      if (layout == H5D_CHUNKED) {
        std::array<hsize_t, H5S_MAX_RANK> chunk{};
        const int rank = H5Pget_chunk(dcpl.get(), H5S_MAX_RANK, chunk.data());
        if (rank < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read its chunk shape");
        // Bytes of one chunk (saturating past the limit); the cache holds two.
        std::uint64_t bytes = element;
        for (int r = 0; r < rank; ++r) bytes = saturating_product(bytes, chunk[static_cast<std::size_t>(r)]);
        if (bytes > kReaderMaxChunkBytes)
          bad(label, "chunks of " + (bytes == kSaturated ? std::string("more than 2^64") : std::to_string(bytes)) +
                         " bytes exceed the reader's limit of " + std::to_string(kReaderMaxChunkBytes >> 20) + " MiB");
        cache =
            static_cast<std::size_t>(std::clamp<std::uint64_t>(2 * bytes, kReaderMinChunkCache, kReaderMaxChunkCache));
      }
      // The data the dataset declares against the bytes it stores.
      SpaceId space(check_id<FormatError>(H5Dget_space(probe.get()), name_ + ": " + label + ": cannot read"));
      const hssize_t points = H5Sget_simple_extent_npoints(space.get());
      if (points < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read its shape");
      const std::uint64_t declared = saturating_product(static_cast<std::uint64_t>(points), element);
      const std::uint64_t stored = H5Dget_storage_size(probe.get());
      if (declared > kExpansionSlack && declared - kExpansionSlack > saturating_product(stored, kMaxExpansion))
        bad(label, "declares " + (declared == kSaturated ? std::string("more than 2^64") : std::to_string(declared)) +
                       " bytes of data but stores " + std::to_string(stored) +
                       " (more than deflate can expand to): the file is damaged or its data was never written");
    }
    PlistId dapl(check_id<FormatError>(H5Pcreate(H5P_DATASET_ACCESS), name_ + ": " + label + ": cannot open"));
    check_status<FormatError>(H5Pset_chunk_cache(dapl.get(), kChunkCacheSlots, cache, 1.0),
                              name_ + ": " + label + ": cannot open");
    return DatasetId(check_id<FormatError>(H5Dopen2(file_.get(), path.c_str(), dapl.get()),
                                           name_ + ": " + label + ": not a readable dataset"));
  }

  // Only the filters whose decoders are safe on any input (zlib's inflate, HDF5's shuffle and
  // Fletcher-32 checksum): HDF5 1.10's scale-offset, n-bit and szip decoders overrun their buffers on
  // malformed chunks.
  void check_filters(hid_t dcpl, const std::string& label) {
    const int n = H5Pget_nfilters(dcpl);
    if (n < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read its filters");
    for (int i = 0; i < n; ++i) {
      unsigned flags = 0;
      std::size_t values = 0;
      std::array<char, 64> filter_name{};
      const H5Z_filter_t f = H5Pget_filter2(dcpl, static_cast<unsigned>(i), &flags, &values, nullptr,
                                            filter_name.size(), filter_name.data(), nullptr);
      if (f < 0) fail_hdf5<FormatError>(name_ + ": " + label + ": cannot read its filters");
      if (f != H5Z_FILTER_DEFLATE && f != H5Z_FILTER_SHUFFLE && f != H5Z_FILTER_FLETCHER32)
        bad(label, "compressed with filter " + std::to_string(f) +
                       (filter_name[0] != '\0' ? " (" + std::string(filter_name.data()) + ")" : "") +
                       "; a reader accepts deflate, shuffle and fletcher32 only");
    }
  }

  std::vector<hsize_t> dataset_dims(hid_t ds, const std::string& label) {
    SpaceId space(check_id<FormatError>(H5Dget_space(ds), name_ + ": " + label + ": cannot read"));
    auto dims = simple_dims(space.get());
    if (!dims) bad(label, "expected an array, found a scalar or empty dataspace");
    return *dims;
  }

  void require_shape(hid_t ds, const std::string& label, const std::vector<hsize_t>& expected,
                     const std::string& meaning) {
    const auto dims = dataset_dims(ds, label);
    if (dims != expected)
      bad(label, "shape " + dims_string(dims) + ", expected " + dims_string(expected) + " " + meaning);
  }

  TypeId dataset_type(hid_t ds, const std::string& label) {
    return TypeId(check_id<FormatError>(H5Dget_type(ds), name_ + ": " + label + ": cannot read"));
  }

  IntColumn open_int_column(const std::string& path, std::uint64_t max) {
    const std::string label = "/" + path;
    DatasetId ds = open_dataset(path);
    TypeId type = dataset_type(ds.get(), label);
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_INTEGER) bad(label, "expected integers, found " + class_name(cls));
    const auto dims = dataset_dims(ds.get(), label);
    if (dims.size() != 1) bad(label, "expected a 1-dimensional dataset, found shape " + dims_string(dims));
    const bool is_signed = H5Tget_sign(type.get()) == H5T_SGN_2;
    return IntColumn(std::move(ds), label, name_, dims[0], is_signed, max);
  }

  // A per-keypoint byte matrix (/descriptors, /cues/bits): 1-byte integers, T x ceil(bits/8).
  DatasetId open_bit_dataset(const std::string& path, std::uint32_t bits, const std::string& meaning, hid_t& mem_type) {
    const std::string label = "/" + path;
    DatasetId ds = open_dataset(path);
    TypeId type = dataset_type(ds.get(), label);
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_INTEGER || H5Tget_size(type.get()) != 1)
      bad(label, "expected bytes (u8), found " + class_name(cls) + " of " + std::to_string(H5Tget_size(type.get())) +
                     " bytes");
    // The bytes are taken as they are: a signed byte type is read as signed bytes (no clamping).
    mem_type = H5Tget_sign(type.get()) == H5T_SGN_2 ? H5T_NATIVE_SCHAR : H5T_NATIVE_UCHAR;
    require_shape(ds.get(), label, {rows_, bytes_for(bits)}, meaning);
    return ds;
  }

  void open_contents() {
    // Attributes: the format tag and version first, so a newer major version is refused before
    // anything else is checked.
    const std::string tag = read_string_attribute("vpr_format");
    if (tag != kFormatTag) bad("attribute 'vpr_format'", "'" + tag + "' is not '" + kFormatTag + "'");
    version_.major = static_cast<std::uint16_t>(read_uint_attribute("version_major", 0xFFFF));
    version_.minor = static_cast<std::uint16_t>(read_uint_attribute("version_minor", 0xFFFF));
    check_readable_version(version_, name_);
    const std::string text = read_string_attribute("header");
    nlohmann::json j;
    try {
      j = json_fields::parse(text, name_ + ": attribute 'header'");
    } catch (const nlohmann::json::exception& e) {
      bad("attribute 'header'", std::string("not valid JSON: ") + e.what());
    }
    header_ = header_from_json(j, name_ + ": attribute 'header'");
    const std::string descriptor_type = read_string_attribute("descriptor_type");
    if (descriptor_type != header_.descriptor)
      bad("attribute 'descriptor_type'",
          "'" + descriptor_type + "' disagrees with the header's descriptor type '" + header_.descriptor + "'");
    const std::uint64_t bits = read_uint_attribute("descriptor_bits", 0xFFFFFFFFULL);
    if (bits != header_.descriptor_bits)
      bad("attribute 'descriptor_bits'", std::to_string(bits) + " disagrees with the header's descriptor bits " +
                                             std::to_string(header_.descriptor_bits));

    // /images/*: one entry per image, offsets one more.
    constexpr std::uint64_t u32_max = 0xFFFFFFFFULL, u64_max = ~std::uint64_t{0};
    ids_ = open_int_column("images/id", u64_max);
    images_ = ids_.size();
    widths_ = open_int_column("images/width", u32_max);
    heights_ = open_int_column("images/height", u32_max);
    offsets_ = open_int_column("images/keypoint_offset", u64_max);
    {
      DatasetId ds = open_dataset("images/name");
      TypeId type = dataset_type(ds.get(), "/images/name");
      const H5T_class_t cls = H5Tget_class(type.get());
      if (cls != H5T_STRING) bad("/images/name", "expected strings, found " + class_name(cls));
      const auto dims = dataset_dims(ds.get(), "/images/name");
      if (dims.size() != 1) bad("/images/name", "expected a 1-dimensional dataset, found shape " + dims_string(dims));
      if (dims[0] != images_)
        bad("/images/name", std::to_string(dims[0]) + " entries, but /images/id has " + std::to_string(images_));
      TypeId mem = string_memory_type(type.get());
      if (!mem) fail_hdf5<FormatError>(name_ + ": /images/name: cannot read");
      names_ = NameColumn(std::move(ds), std::move(mem), name_, images_);
    }
    for (const IntColumn* c : {&widths_, &heights_}) {
      if (c->size() != images_)
        bad(c == &widths_ ? "/images/width" : "/images/height",
            std::to_string(c->size()) + " entries, but /images/id has " + std::to_string(images_));
    }
    if (offsets_.size() != images_ + 1)
      bad("/images/keypoint_offset", std::to_string(offsets_.size()) + " entries, expected " +
                                         std::to_string(images_ + 1) + " (one more than the " +
                                         std::to_string(images_) + " images)");

    // /keypoints: compound with the six named members (others are ignored).
    keypoints_ = open_dataset("keypoints");
    {
      TypeId type = dataset_type(keypoints_.get(), "/keypoints");
      const H5T_class_t cls = H5Tget_class(type.get());
      if (cls != H5T_COMPOUND) bad("/keypoints", "expected a compound type, found " + class_name(cls));
      const std::pair<const char*, H5T_class_t> members[] = {{"x", H5T_FLOAT},        {"y", H5T_FLOAT},
                                                             {"size", H5T_FLOAT},     {"angle", H5T_FLOAT},
                                                             {"response", H5T_FLOAT}, {"octave", H5T_INTEGER}};
      for (const auto& [member, want] : members) {
        const int index = H5Tget_member_index(type.get(), member);
        if (index < 0) {
          H5Eclear2(H5E_DEFAULT);
          bad("/keypoints", std::string("member '") + member + "' missing");
        }
        const H5T_class_t got = H5Tget_member_class(type.get(), static_cast<unsigned>(index));
        if (got != want)
          bad("/keypoints",
              std::string("member '") + member + "' is " + class_name(got) + ", expected " + class_name(want));
      }
      const auto dims = dataset_dims(keypoints_.get(), "/keypoints");
      if (dims.size() != 1) bad("/keypoints", "expected a 1-dimensional dataset, found shape " + dims_string(dims));
      rows_ = dims[0];
    }
    keypoint_mem_type_ = keypoint_memory_type();

    descriptors_ =
        open_bit_dataset("descriptors", header_.descriptor_bits,
                         "(keypoints x ceil(" + std::to_string(header_.descriptor_bits) + "/8))", descriptors_type_);
    if (!header_.cue_values.empty()) {
      cue_values_ = open_dataset("cues/values");
      TypeId type = dataset_type(cue_values_.get(), "/cues/values");
      const H5T_class_t cls = H5Tget_class(type.get());
      if (cls != H5T_FLOAT && cls != H5T_INTEGER) bad("/cues/values", "expected numbers, found " + class_name(cls));
      require_shape(cue_values_.get(), "/cues/values", {rows_, header_.cue_values.size()},
                    "(keypoints x " + std::to_string(header_.cue_values.size()) + " cue value names)");
    }
    if (header_.cue_bits > 0)
      cue_bits_ = open_bit_dataset("cues/bits", header_.cue_bits,
                                   "(keypoints x ceil(" + std::to_string(header_.cue_bits) + "/8))", cue_bits_type_);

    // Offsets start at 0 and end at the keypoint count; the ones between are checked as read.
    const std::uint64_t first = offsets_.read_one(0);
    if (first != 0) bad("/images/keypoint_offset[0]", "offset " + std::to_string(first) + ", expected 0");
    const std::uint64_t last = offsets_.read_one(images_);
    if (last != rows_)
      bad("/images/keypoint_offset[" + std::to_string(images_) + "]",
          "offset " + std::to_string(last) + ", expected the " + std::to_string(rows_) + " rows of /keypoints");
  }

  // Reads rows [first, first + n) of `ds` (rank 1 if cols == 0, else rows x cols) into `out`, whose
  // rows are mem_cols elements apart.
  void read_rows(const DatasetId& ds, const char* label, const std::string& what, hid_t mem_type, hsize_t first,
                 hsize_t n, hsize_t cols, hsize_t mem_cols, void* out) {
    if (n == 0) return;
    const std::string context =
        what + ": " + label + ": cannot read rows " + std::to_string(first) + ".." + std::to_string(first + n);
    const int rank = cols == 0 ? 1 : 2;
    SpaceId file_space(check_id<FormatError>(H5Dget_space(ds.get()), context));
    const hsize_t start[2] = {first, 0};
    const hsize_t count[2] = {n, cols};
    check_status<FormatError>(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
                              context);
    const hsize_t mem_dims[2] = {n, mem_cols};
    SpaceId mem_space(check_id<FormatError>(H5Screate_simple(rank, mem_dims, nullptr), context));
    if (rank == 2 && mem_cols != cols) {
      const hsize_t zero[2] = {0, 0};
      check_status<FormatError>(H5Sselect_hyperslab(mem_space.get(), H5S_SELECT_SET, zero, nullptr, count, nullptr),
                                context);
    }
    check_status<FormatError>(H5Dread(ds.get(), mem_type, mem_space.get(), file_space.get(), dxpl_.get(), out),
                              context);
  }

  void read_bits(const DatasetId& ds, const char* label, const std::string& what, hid_t mem_type, std::uint32_t bits,
                 hsize_t first, hsize_t n, BitMatrix& out) {
    if (out.bits() != bits) out = BitMatrix(bits);
    out.clear();
    out.resize(static_cast<std::size_t>(n));  // zero-filled: bytes past each row's end stay zero
    read_rows(ds, label, what, mem_type, first, n, out.row_bytes(), out.stride_words() * 8, out.data());
    if (out.padding_dirty()) {
      const std::size_t last = out.row_bytes() - 1;
      for (std::size_t r = 0; r < out.rows(); ++r) {
        const std::uint8_t byte = reinterpret_cast<const std::uint8_t*>(out.row(r))[last];
        if (bits % 8 != 0 && (byte >> (bits % 8)) != 0)
          throw FormatError(what + ": " + label + ": keypoint " + std::to_string(r) + " (row " +
                            std::to_string(first + r) + "): padding bits past bit " + std::to_string(bits) +
                            " are set");
      }
      throw FormatError(what + ": " + label + ": padding bits past bit " + std::to_string(bits) + " are set");
    }
  }

  // Declared first: the file image must outlive every HDF5 handle that reads from it.
  std::vector<std::uint8_t> image_;
  std::string path_;  // the file on disk; empty for a file image
  BorrowedImage borrowed_;
  PlistId dxpl_ = transfer_plist(kReadConversionBuffer);
  FileId file_;
  Header header_;
  FormatVersion version_;
  hsize_t images_ = 0;
  hsize_t rows_ = 0;  // T, the keypoint rows
  IntColumn ids_, widths_, heights_, offsets_;
  NameColumn names_;
  DatasetId keypoints_, descriptors_, cue_values_, cue_bits_;
  hid_t descriptors_type_ = H5I_INVALID_HID, cue_bits_type_ = H5I_INVALID_HID;  // library-owned native types
  TypeId keypoint_mem_type_;
  hsize_t next_ = 0;
  std::uint64_t row_ = 0;
};

}  // namespace

std::unique_ptr<DescriptorReader> make_hdf5_reader_file(const std::string& path, const std::string& name) {
  return std::make_unique<Hdf5Reader>(path, name);
}

std::unique_ptr<DescriptorReader> make_hdf5_reader_image(std::vector<std::uint8_t> image, const std::string& name) {
  return std::make_unique<Hdf5Reader>(FromImage{}, std::move(image), name);
}

std::unique_ptr<DescriptorWriter> make_hdf5_writer(const std::string& path, const Header& header) {
  return std::make_unique<Hdf5Writer>(path, header);
}

}  // namespace vpr::io::detail

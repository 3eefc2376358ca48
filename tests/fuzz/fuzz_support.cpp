// The fuzz targets' shared frame: registry, the error contract, in-memory inputs, round trips.
#include "fuzz_target.hpp"

#include <vpr/eval/ground_truth.hpp>
#include <vpr/io/byte_io.hpp>

#include <sys/mman.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <typeinfo>

#include <vpr/core/error.hpp>
#include <vpr/io/byte_io.hpp>
#include <vpr/io/codecs.hpp>

namespace vpr::fuzz {

void check_ground_truth_round_trip(const eval::GroundTruth& gt, const char* target) {
  const std::string text = eval::ground_truth_tsv(gt);
  eval::GroundTruth back;
  try {
    const MemFile file({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
    back = eval::read_ground_truth_tsv(file.path());
  } catch (const Error& e) {
    fail(std::string("target ") + target + ": ground truth the reader accepted does not read back: " + e.what());
  }
  bool same = gt.queries() == back.queries();
  for (const auto& q : gt.queries())
    if (same && gt.labels(q) != back.labels(q)) same = false;
  check(same, std::string("target ") + target + ": the TSV round trip changed the ground truth");
}

void check_refuses_long_line(Bytes data, void (*read)(Bytes), const char* target) {
  std::vector<std::uint8_t> longer(data.begin(), data.end());
  longer.push_back('\n');
  longer.insert(longer.end(), io::kMaxLineBytes + 1, 'x');
  longer.push_back('\n');
  try {
    read(longer);
  } catch (const Error&) {
    return;
  }
  fail(std::string("target ") + target + ": an input with a line past the 1 MiB limit was accepted");
}

std::vector<Target>& targets() {
  static std::vector<Target> all;
  return all;
}

bool add_target(const char* name, Entry entry) {
  targets().push_back({name, entry});
  return true;
}

const Target* find_target(const std::string& name) {
  for (const Target& t : targets())
    if (name == t.name) return &t;
  return nullptr;
}

void fail(const std::string& what) {
  std::fprintf(stderr, "vpr-fuzz: FINDING: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

std::string run_target(const Target& target, Bytes data) {
  const std::string who = std::string("target ") + target.name + ": ";
  try {
    target.entry(data);
  } catch (const Error& e) {
    // The contract: a clear error. It must say something.
    check(e.what() != nullptr && e.what()[0] != '\0', who + "a vpr::Error with an empty message");
    return e.what();
  } catch (const std::exception& e) {
    fail(who + "an exception that is not a vpr::Error escaped the reader: " + typeid(e).name() + ": " + e.what());
  } catch (...) {
    fail(who + "a non-standard exception escaped the reader");
  }
  return {};
}

MemFile::MemFile(Bytes data) {
  fd_ = ::memfd_create("vpr-fuzz-input", MFD_CLOEXEC);
  if (fd_ < 0) fail("memfd_create failed");
  std::size_t done = 0;
  while (done < data.size()) {
    const ssize_t w = ::write(fd_, data.data() + done, data.size() - done);
    if (w <= 0) fail("cannot write the in-memory input file");
    done += static_cast<std::size_t>(w);
  }
  path_ = "/proc/self/fd/" + std::to_string(fd_);
}

MemFile::~MemFile() {
  if (fd_ >= 0) ::close(fd_);
}

namespace {

struct Scratch {
  std::filesystem::path dir;
  Scratch() {
    const char* base = std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : "/tmp";
    std::string pattern = std::string(base) + "/vpr-fuzz-XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) fail("cannot create a scratch folder in " + std::string(base));
    dir = pattern;
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

}  // namespace

std::string scratch_path(const std::string& leaf) {
  static Scratch scratch;
  return (scratch.dir / leaf).string();
}

std::vector<std::uint8_t> slurp(const std::string& path) {
  io::ByteSource source(path);
  return source.read_all();
}

std::string as_text(Bytes data) { return {reinterpret_cast<const char*>(data.data()), data.size()}; }

DescriptorSet decode_set(Bytes data, io::Encoding encoding) {
  std::unique_ptr<io::DescriptorReader> reader;
  std::unique_ptr<MemFile> file;
  switch (encoding) {
    case io::Encoding::hdf5:
      reader = io::detail::make_hdf5_reader_image({data.begin(), data.end()}, "fuzz input");
      break;
    case io::Encoding::stream:
    case io::Encoding::text: {
      file = std::make_unique<MemFile>(data);
      auto source = std::make_unique<io::ByteSource>(file->path());
      reader = encoding == io::Encoding::stream ? io::detail::make_stream_reader(std::move(source))
                                                : io::detail::make_text_reader(std::move(source));
      break;
    }
  }
  DescriptorSet set;
  set.header = reader->header();
  ImageRecord record;
  while (reader->next(record)) set.images.push_back(record);
  return set;
}

std::vector<std::uint8_t> encode_set(const DescriptorSet& set, io::Encoding encoding) {
  const std::string path = scratch_path("round-trip." + io::to_string(encoding));
  io::write_set(path, encoding, set);
  auto bytes = slurp(path);
  std::filesystem::remove(path);
  return bytes;
}

void check_set_round_trips(const DescriptorSet& set, const char* target) {
  const std::string who = std::string("target ") + target + ": ";
  std::vector<std::uint8_t> reference;
  try {
    reference = encode_set(set, io::Encoding::stream);
  } catch (const Error& e) {
    fail(who + "the stream writer refuses a set the reader accepted: " + e.what());
  }
  for (const io::Encoding e : {io::Encoding::stream, io::Encoding::text, io::Encoding::hdf5}) {
    const std::string via = who + "round trip through " + io::to_string(e) + ": ";
    std::vector<std::uint8_t> again;
    try {
      const DescriptorSet back = decode_set(encode_set(set, e), e);
      again = encode_set(back, io::Encoding::stream);
    } catch (const Error& err) {
      fail(via + "a set the reader accepted fails: " + err.what());
    }
    check(again == reference, via + "the set changed");
  }
}

}  // namespace vpr::fuzz

// The fuzz targets' shared frame (tests/fuzz/README.md). A target is a function of the input bytes
// that feeds them to one reader and checks what came back; VPR_FUZZ_TARGET registers it under a
// name. The same sources build two ways: with clang and libFuzzer (one executable per target,
// fuzz_main.cpp) and with the normal compiler into vpr-fuzz-replay (replay_main.cpp), which feeds the
// committed regressions and seeds to every target in ctest.
//
// The contract a target asserts: the reader returns a result or throws a vpr::Error. Any other
// exception (std::bad_alloc, nlohmann::json's, std::out_of_range, ...) and a result that does not
// survive a round trip are bugs: run_target() reports them and aborts, as a crash would.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/core/error.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace vpr::eval {
class GroundTruth;
}

namespace vpr::fuzz {

using Bytes = std::span<const std::uint8_t>;
using Entry = void (*)(Bytes);

struct Target {
  const char* name;
  Entry entry;
};

// Every target linked into this executable, in registration order.
std::vector<Target>& targets();
bool add_target(const char* name, Entry entry);
const Target* find_target(const std::string& name);

// Runs `target` on `data`: returns when the entry returned ("" : the input was accepted) or threw a
// vpr::Error (its message); aborts naming the target and the exception otherwise.
std::string run_target(const Target& target, Bytes data);

// A finding that is not a crash (a round trip that changed the data): prints it and aborts.
[[noreturn]] void fail(const std::string& what);
inline void check(bool ok, const std::string& what) {
  if (!ok) fail(what);
}

// The input as a file for the readers that take a path: an anonymous in-memory file (memfd), named
// /proc/self/fd/N, removed when this goes out of scope.
class MemFile {
 public:
  explicit MemFile(Bytes data);
  ~MemFile();
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  int fd_ = -1;
  std::string path_;
};

// A private scratch folder for the writers of the round trips (created once per process, removed
// at exit), and a path in it.
std::string scratch_path(const std::string& leaf);
// The bytes of a file.
std::vector<std::uint8_t> slurp(const std::string& path);
std::string as_text(Bytes data);

// Descriptor sets: decode bytes of one encoding (HDF5 through the file image, as from a pipe), and
// encode a set into bytes of one encoding.
DescriptorSet decode_set(Bytes data, io::Encoding encoding);
std::vector<std::uint8_t> encode_set(const DescriptorSet& set, io::Encoding encoding);
// The round trips of a set a reader accepted: its stream bytes are a fixed point of decode(encode)
// in every encoding, so no codec loses or changes anything it accepted.
void check_set_round_trips(const DescriptorSet& set, const char* target);

// A ground truth a reader accepted, written as the TSV (eval::ground_truth_tsv), must read back to
// the same queries in the same order with the same labels.
void check_ground_truth_round_trip(const eval::GroundTruth& gt, const char* target);

// The line limit of the text readers (io::LineReader, 1 MiB): `data` followed by one line a byte
// longer than the limit must be refused with a vpr::Error, whatever `data` holds (fuzz inputs are
// at most 64 KiB, so the limit is otherwise never reached). `read` reads bytes as the target does.
void check_refuses_long_line(Bytes data, void (*read)(Bytes), const char* target);

}  // namespace vpr::fuzz

#define VPR_FUZZ_TARGET(NAME)                                     \
  static void vpr_fuzz_entry_##NAME(::vpr::fuzz::Bytes data);     \
  [[maybe_unused]] static const bool vpr_fuzz_registered_##NAME = \
      ::vpr::fuzz::add_target(#NAME, &vpr_fuzz_entry_##NAME);     \
  static void vpr_fuzz_entry_##NAME(::vpr::fuzz::Bytes data)

// The Python module `vpr` (docs/python.md): what its translation units share. A DescriptorSet
// holds a whole set in contiguous arrays (one row of file-order bytes per descriptor), so that numpy
// views it without a copy; the library sees it through a DescriptorReader / DescriptorWriter, one
// record at a time, as it sees a file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <pybind11/pybind11.h>
#include <nlohmann/json.hpp>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace vpr::python {

namespace py = pybind11;

struct ImageMeta {
  std::uint64_t id = 0;
  std::string name;
  std::uint32_t width = 0;
  std::uint32_t height = 0;
};

// A whole descriptor set: image k owns rows offsets[k] .. offsets[k + 1] of every per-descriptor array.
struct Set {
  Header header;
  std::vector<ImageMeta> images;
  std::vector<std::uint64_t> offsets{0};
  std::vector<std::uint8_t> descriptors;  // rows x bytes_for(descriptor_bits)
  std::vector<Keypoint> keypoints;        // rows
  std::vector<float> cue_values;          // rows x header.cue_values.size()
  std::vector<std::uint8_t> cue_bits;     // rows x bytes_for(cue_bits)

  std::size_t rows() const { return keypoints.size(); }
  std::size_t row_bytes() const { return bytes_for(header.descriptor_bits); }
  std::size_t cue_row_bytes() const { return bytes_for(header.cue_bits); }
  void append(const ImageRecord& record);
  ImageRecord record(std::size_t k) const;
};

// The set's records, as a reader of a file would give them (validated against the header).
class SetReader : public io::DescriptorReader {
 public:
  explicit SetReader(const Set& set, std::string name = "the descriptor set")
      : io::DescriptorReader(std::move(name)), set_(set) {}
  const Header& header() const override { return set_.header; }
  io::Encoding encoding() const override { return io::Encoding::stream; }
  FormatVersion version() const override { return kDescriptorSetVersion; }
  std::optional<std::uint64_t> image_count() const override { return set_.images.size(); }
  bool next(ImageRecord& out) override;

 private:
  const Set& set_;
  std::size_t next_ = 0;
};

// Appends the records written to `set` (whose header is the writer's).
class SetWriter : public io::DescriptorWriter {
 public:
  explicit SetWriter(Set& set, std::string name = "the descriptor set")
      : io::DescriptorWriter(std::move(name)), set_(set) {}
  void write(const ImageRecord& record) override;
  void finish() override {}

 private:
  Set& set_;
};

// JSON <-> Python objects (through the json module: the documents are small).
py::object to_python(const nlohmann::json& j);
nlohmann::json from_python(const py::handle& o);
// 0 = every core, as the tools' -t 0.
unsigned threads_or_cores(unsigned threads);

void bind_sets(py::module_& m);
void bind_search(py::module_& m);
void bind_merge(py::module_& m);
void bind_verify(py::module_& m);

}  // namespace vpr::python

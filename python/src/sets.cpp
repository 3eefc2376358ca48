// The descriptor-set half of the module: DescriptorSet, read/write, extract, augment, the exceptions.
#include <filesystem>
#include <memory>
#include <thread>
#include <unordered_map>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <opencv2/core.hpp>

#include <vpr/core/error.hpp>
#include <vpr/core/json_fields.hpp>
#include <vpr/core/name.hpp>
#include <vpr/core/parallel.hpp>
#include <vpr/cues/augmenter.hpp>
#include <vpr/cues/cue_spec.hpp>
#include <vpr/features/extract_images.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/byte_io.hpp>

#include "bindings.hpp"

namespace vpr::python {

void Set::append(const ImageRecord& record) {
  images.push_back({record.id, record.name, record.width, record.height});
  const std::size_t n = record.size(), rb = row_bytes(), cb = cue_row_bytes(), at = rows();
  descriptors.resize((at + n) * rb);
  for (std::size_t r = 0; r < n; ++r) record.descriptors.copy_row_bytes(r, descriptors.data() + (at + r) * rb);
  if (cb > 0) {
    cue_bits.resize((at + n) * cb);
    for (std::size_t r = 0; r < n; ++r) record.cue_bits.copy_row_bytes(r, cue_bits.data() + (at + r) * cb);
  }
  keypoints.insert(keypoints.end(), record.keypoints.begin(), record.keypoints.end());
  cue_values.insert(cue_values.end(), record.cue_values.begin(), record.cue_values.end());
  offsets.push_back(rows());
}

ImageRecord Set::record(std::size_t k) const {
  ImageRecord r = ImageRecord::empty_for(header);
  const ImageMeta& m = images.at(k);
  r.id = m.id;
  r.name = m.name;
  r.width = m.width;
  r.height = m.height;
  const std::size_t from = offsets[k], n = offsets[k + 1] - from, rb = row_bytes(), cb = cue_row_bytes();
  const std::size_t channels = header.cue_values.size();
  r.keypoints.assign(keypoints.begin() + static_cast<std::ptrdiff_t>(from),
                     keypoints.begin() + static_cast<std::ptrdiff_t>(from + n));
  r.descriptors.assign_bytes(n, {descriptors.data() + from * rb, n * rb});
  if (cb > 0) r.cue_bits.assign_bytes(n, {cue_bits.data() + from * cb, n * cb});
  r.cue_values.assign(cue_values.begin() + static_cast<std::ptrdiff_t>(from * channels),
                      cue_values.begin() + static_cast<std::ptrdiff_t>((from + n) * channels));
  return r;
}

bool SetReader::next(ImageRecord& out) {
  if (next_ >= set_.images.size()) return false;
  out = set_.record(next_);
  validate(out, set_.header, name_ + ": image " + std::to_string(next_));
  ++next_;
  return true;
}

void SetWriter::write(const ImageRecord& record) {
  validate(record, set_.header, name_ + ": image " + std::to_string(set_.images.size()));
  set_.append(record);
}

py::object to_python(const nlohmann::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

nlohmann::json from_python(const py::handle& o) {
  return json_fields::parse(py::module_::import("json").attr("dumps")(o).cast<std::string>(), "Python value");
}

unsigned threads_or_cores(unsigned threads) {
  return threads > 0 ? threads : std::max(1U, std::thread::hardware_concurrency());
}

namespace {

using SetPtr = std::shared_ptr<Set>;

// Every record of `reader` into a new set. A file of `bytes` holds at most bytes / row bytes
// descriptors: reserving that (address space; only the pages written become resident) spares the
// copies of growing arrays, and the freed old arrays, which the allocator would keep resident.
SetPtr read_all(io::DescriptorReader& reader, std::uint64_t bytes) {
  auto set = std::make_shared<Set>();
  set->header = reader.header();
  if (auto n = reader.image_count()) set->images.reserve(*n);
  const std::size_t rows = static_cast<std::size_t>(bytes) / std::max<std::size_t>(1, set->row_bytes());
  set->descriptors.reserve(rows * set->row_bytes());
  set->keypoints.reserve(rows);
  ImageRecord record;
  while (reader.next(record)) set->append(record);
  return set;
}

SetPtr read_path(const std::string& path) {
  py::gil_scoped_release release;
  auto reader = io::open_reader(path);
  std::error_code ec;
  const auto size = std::filesystem::file_size(path, ec);
  return read_all(*reader, ec ? 0 : size);
}

SetPtr read_bytes(const py::bytes& data) {
  const std::string_view view = data;  // the bytes object outlives the call
  py::gil_scoped_release release;
  auto reader = io::open_reader(std::make_unique<io::ByteSource>(io::ByteSource::InMemory{}, view, "bytes"));
  return read_all(*reader, view.size());
}

void write_path(const Set& set, const std::string& path, const std::string& encoding) {
  const io::Encoding e = encoding == "auto" ? io::encoding_for_path(path) : io::parse_encoding(encoding);
  py::gil_scoped_release release;
  auto writer = io::open_writer(path, e, set.header);
  SetReader reader(set);
  ImageRecord record;
  while (reader.next(record)) writer->write(record);
  writer->finish();
}

// The writers write files (HDF5 needs one): bytes go through a private temporary folder.
py::bytes write_bytes(const Set& set, const std::string& encoding) {
  std::string dir = (std::filesystem::temp_directory_path() / "vpr-python-XXXXXX").string();
  if (::mkdtemp(dir.data()) == nullptr) throw IoError(dir + ": cannot create a temporary folder");
  struct Remove {
    std::string dir;
    ~Remove() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  } remove{dir};
  const std::string file = dir + "/set";
  write_path(set, file, encoding == "auto" ? "stream" : encoding);
  const std::vector<std::uint8_t> bytes = io::ByteSource(file).read_all();
  return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
}

// A read-only numpy view of `data` (rows x cols of T) that keeps `owner` alive.
template <class T>
py::array view(const py::object& owner, const T* data, std::size_t rows, std::size_t cols, bool matrix) {
  static const T empty{};
  const T* p = data != nullptr ? data : &empty;
  py::array a = matrix ? py::array_t<T>({rows, cols}, {cols * sizeof(T), sizeof(T)}, p, owner)
                       : py::array_t<T>({rows}, {sizeof(T)}, p, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// The Python side (vpr/__init__.py) checks types and ranges without casting; here the arrays are of
// their exact dtypes and every record is checked as a reader checks it.
SetPtr from_arrays(const py::dict& header_json, py::array_t<std::uint8_t, py::array::c_style> descriptors,
                   py::array_t<std::uint64_t, py::array::c_style> offsets, const std::vector<std::string>& names,
                   py::array_t<Keypoint, py::array::c_style> keypoints,
                   py::array_t<std::uint64_t, py::array::c_style> ids,
                   py::array_t<std::uint64_t, py::array::c_style> widths,
                   py::array_t<std::uint64_t, py::array::c_style> heights,
                   py::array_t<float, py::array::c_style> cue_values,
                   py::array_t<std::uint8_t, py::array::c_style> cue_bits) {
  auto set = std::make_shared<Set>();
  set->header = header_from_json(from_python(header_json), "from_arrays: header");
  validate(set->header, "from_arrays: header");
  const std::size_t images = names.size();
  const auto entries = [](const py::array& a) { return a.ndim() == 1 ? static_cast<std::size_t>(a.shape(0)) : 0; };
  if (offsets.ndim() != 1 || entries(offsets) != images + 1)
    throw UsageError("from_arrays: offsets must have one entry per image plus one (" + std::to_string(images + 1) +
                     ")");
  for (const auto& [column, a] : {std::pair{"ids", &ids}, {"widths", &widths}, {"heights", &heights}})
    if (a->ndim() != 1 || entries(*a) != images)
      throw UsageError(std::string("from_arrays: ") + column + " needs one entry per name (" + std::to_string(images) +
                       ")");
  const std::size_t rows = static_cast<std::size_t>(keypoints.size());
  const std::size_t rb = set->row_bytes(), cb = set->cue_row_bytes(), ch = set->header.cue_values.size();
  if (keypoints.ndim() != 1) throw UsageError("from_arrays: keypoints must be 1-D (one per descriptor)");
  if (descriptors.ndim() != 2 || static_cast<std::size_t>(descriptors.shape(0)) != rows ||
      static_cast<std::size_t>(descriptors.shape(1)) != rb)
    throw UsageError("from_arrays: descriptors must be (" + std::to_string(rows) + ", " + std::to_string(rb) +
                     ") uint8 for " + std::to_string(rows) + " keypoints of " +
                     std::to_string(set->header.descriptor_bits) + " bits");
  const std::uint64_t* off = offsets.data();
  if (off[0] != 0 || off[images] != rows)
    throw UsageError("from_arrays: offsets must run from 0 to the row count (" + std::to_string(rows) + ")");
  for (std::size_t k = 0; k < images; ++k)
    if (off[k + 1] < off[k])
      throw UsageError("from_arrays: offsets must not decrease (offsets[" + std::to_string(k + 1) +
                       "] = " + std::to_string(off[k + 1]) + " < offsets[" + std::to_string(k) + "])");
  const auto shaped = [&](const py::array& a, std::size_t cols) {
    return a.ndim() == 2 && static_cast<std::size_t>(a.shape(0)) == rows &&
           static_cast<std::size_t>(a.shape(1)) == cols;
  };
  if (!shaped(cue_values, ch))
    throw UsageError("from_arrays: cue_values must be (" + std::to_string(rows) + ", " + std::to_string(ch) + ")");
  if (!shaped(cue_bits, cb))
    throw UsageError("from_arrays: cue_bits must be (" + std::to_string(rows) + ", " + std::to_string(cb) + ")");
  // Names as the readers that rely on them check them (formats/descriptor-set.md sec. 2: valid and
  // unique), ids unique as vpr-inspect --check wants them.
  UniqueNames unique;
  std::unordered_map<std::uint64_t, std::size_t> first_id;
  for (std::size_t k = 0; k < images; ++k) {
    const std::string where = "from_arrays: names[" + std::to_string(k) + "]";
    unique.add(names[k], where);
    for (const auto& [column, a] : {std::pair{"widths", &widths}, {"heights", &heights}})
      if (a->data()[k] > std::numeric_limits<std::uint32_t>::max())
        throw UsageError(std::string("from_arrays: ") + column + "[" + std::to_string(k) +
                         "] = " + std::to_string(a->data()[k]) + " is out of range (0..4294967295)");
    if (const auto [it, fresh] = first_id.emplace(ids.data()[k], k); !fresh)
      throw FormatError("from_arrays: ids[" + std::to_string(k) + "] = " + std::to_string(ids.data()[k]) +
                        " is used by ids[" + std::to_string(it->second) + "]; ids are unique within a set");
  }
  set->descriptors.assign(descriptors.data(), descriptors.data() + rows * rb);
  set->keypoints.assign(keypoints.data(), keypoints.data() + rows);
  set->cue_values.assign(cue_values.data(), cue_values.data() + rows * ch);
  set->cue_bits.assign(cue_bits.data(), cue_bits.data() + rows * cb);
  set->offsets.assign(off, off + images + 1);
  for (std::size_t k = 0; k < images; ++k)
    set->images.push_back({ids.data()[k], names[k], static_cast<std::uint32_t>(widths.data()[k]),
                           static_cast<std::uint32_t>(heights.data()[k])});
  // Every record as a reader would check it (widths, padding bits, finite values, names).
  SetReader check(*set, "from_arrays");
  ImageRecord record;
  while (check.next(record)) {
  }
  return set;
}

features::ExtractorOptions extractor_options(const std::string& descriptor, const std::string& detector,
                                             std::uint32_t max_features) {
  features::ExtractorOptions o;
  o.descriptor = descriptor;
  o.detector = detector;
  o.max_features = max_features;
  return o;
}

// The images of paths (named as given) or, with `list`, of an image list (vpr-extract --list).
SetPtr extract_paths(const std::vector<std::string>& paths, const std::string& list, const std::string& descriptor,
                     const std::string& detector, std::uint32_t max_features, unsigned threads) {
  py::gil_scoped_release release;
  const auto entries = list.empty() ? features::image_arguments(paths) : features::read_image_list(list);
  if (entries.empty()) throw UsageError("extract: no images given");
  const features::Extractor extractor(extractor_options(descriptor, detector, max_features));
  features::set_opencv_threads(1);  // parallel across images instead, as vpr-extract
  auto set = std::make_shared<Set>();
  set->header = extractor.header();
  std::vector<std::size_t> positions(entries.size());
  for (std::size_t i = 0; i < positions.size(); ++i) positions[i] = i;
  SetWriter writer(*set, "extract");
  features::extract_images(entries, positions, image::Limits{}, extractor, writer, threads_or_cores(threads));
  return set;
}

SetPtr extract_arrays(const std::vector<py::array_t<std::uint8_t, py::array::c_style>>& images,
                      const std::vector<std::string>& names, const std::string& descriptor, const std::string& detector,
                      std::uint32_t max_features, unsigned threads) {
  UniqueNames unique;  // as from_arrays: the names the readers that rely on them would take
  for (std::size_t k = 0; k < names.size(); ++k) unique.add(names[k], "extract: names[" + std::to_string(k) + "]");
  std::vector<cv::Mat> mats;
  for (const auto& a : images) {
    if (a.ndim() != 2)
      throw UsageError("extract: an image array must be 2-D uint8 (grey), not " + std::to_string(a.ndim()) + "-D");
    mats.emplace_back(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), CV_8UC1,
                      const_cast<std::uint8_t*>(a.data()));  // NOLINT: read only; the arrays outlive the call
  }
  py::gil_scoped_release release;
  const features::Extractor extractor(extractor_options(descriptor, detector, max_features));
  features::set_opencv_threads(1);
  auto set = std::make_shared<Set>();
  set->header = extractor.header();
  SetWriter writer(*set, "extract");
  parallel_ordered<ImageRecord>(
      mats.size(), threads_or_cores(threads), 0,
      [&](std::size_t k) {
        ImageRecord r = extractor.extract(features::checked_gray(mats[k], "extract"));
        r.id = k;
        r.name = names[k];
        r.width = static_cast<std::uint32_t>(mats[k].cols);
        r.height = static_cast<std::uint32_t>(mats[k].rows);
        return r;
      },
      [&](std::size_t, ImageRecord r) { writer.write(r); });
  return set;
}

SetPtr augment(const Set& input, const std::vector<std::string>& cues, std::uint32_t weight, const std::string& mode,
               const std::string& out_of_range, unsigned threads) {
  cues::AugmentOptions opt;
  for (const auto& text : cues) opt.cues.push_back(cues::parse_cue_spec(text));
  if (weight > cues::kMaxBits)
    throw UsageError("weight " + std::to_string(weight) + " is out of range (0.." + std::to_string(cues::kMaxBits) +
                     ")");
  opt.weight = weight;
  opt.mode = cues::parse_mode(mode, "mode");
  opt.out_of_range = cues::parse_out_of_range(out_of_range, "out_of_range");
  py::gil_scoped_release release;
  const cues::Augmenter augmenter(input.header, opt);
  auto set = std::make_shared<Set>();
  set->header = augmenter.header();
  SetReader reader(input);
  SetWriter writer(*set, "augment");
  cues::augment_stream(reader, writer, augmenter, threads_or_cores(threads));
  return set;
}

}  // namespace

void bind_sets(py::module_& m) {
  // vpr errors as Python's: bad data, bad parameters, I/O (docs/python.md sec. Errors).
  static py::handle format_error = PyErr_NewException("vpr.FormatError", PyExc_Exception, nullptr);
  static py::handle truncated_error = PyErr_NewException("vpr.TruncatedError", format_error.ptr(), nullptr);
  static py::handle version_error = PyErr_NewException("vpr.VersionError", format_error.ptr(), nullptr);
  m.attr("FormatError") = format_error;
  m.attr("TruncatedError") = truncated_error;
  m.attr("VersionError") = version_error;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const TruncatedError& e) {
      PyErr_SetString(truncated_error.ptr(), e.what());
    } catch (const VersionError& e) {
      PyErr_SetString(version_error.ptr(), e.what());
    } catch (const FormatError& e) {
      PyErr_SetString(format_error.ptr(), e.what());
    } catch (const UsageError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const cues::LayoutError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const Error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  PYBIND11_NUMPY_DTYPE(Keypoint, x, y, size, angle, response, octave);
  m.attr("keypoint_dtype") = py::dtype::of<Keypoint>();

  py::class_<Set, SetPtr>(m, "DescriptorSet", "A whole descriptor set in memory (formats/descriptor-set.md)")
      .def_property_readonly("header", [](const Set& s) { return to_python(to_json(s.header)); })
      .def_property_readonly("descriptor", [](const Set& s) { return s.header.descriptor; })
      .def_property_readonly("descriptor_bits", [](const Set& s) { return s.header.descriptor_bits; })
      .def_property_readonly("augmented_bits", [](const Set& s) { return s.header.augmented_bits(); })
      .def_property_readonly("layout", [](const Set& s) { return s.header.layout_string(); })
      .def_property_readonly("size", &Set::rows, "number of descriptors")
      .def("__len__", [](const Set& s) { return s.images.size(); })
      .def_property_readonly("descriptors",
                             [](const py::object& self) {
                               const Set& s = self.cast<const Set&>();
                               return view(self, s.descriptors.data(), s.rows(), s.row_bytes(), true);
                             })
      .def_property_readonly("keypoints",
                             [](const py::object& self) {
                               const Set& s = self.cast<const Set&>();
                               return view(self, s.keypoints.data(), s.rows(), 1, false);
                             })
      .def_property_readonly("offsets",
                             [](const py::object& self) {
                               const Set& s = self.cast<const Set&>();
                               return view(self, s.offsets.data(), s.offsets.size(), 1, false);
                             })
      .def_property_readonly("cue_values",
                             [](const py::object& self) {
                               const Set& s = self.cast<const Set&>();
                               return view(self, s.cue_values.data(), s.rows(), s.header.cue_values.size(), true);
                             })
      .def_property_readonly("cue_bits",
                             [](const py::object& self) {
                               const Set& s = self.cast<const Set&>();
                               return view(self, s.cue_bits.data(), s.rows(), s.cue_row_bytes(), true);
                             })
      .def("_image_columns",
           [](const Set& s) {
             std::vector<std::uint64_t> ids;
             std::vector<std::string> names;
             std::vector<std::uint32_t> widths, heights;
             for (const auto& i : s.images) {
               ids.push_back(i.id);
               names.push_back(i.name);
               widths.push_back(i.width);
               heights.push_back(i.height);
             }
             return py::make_tuple(ids, names, widths, heights);
           })
      .def("__eq__", [](const Set& a, const Set& b) {
        return a.header == b.header && a.offsets == b.offsets && a.descriptors == b.descriptors &&
               a.keypoints == b.keypoints && a.cue_values == b.cue_values && a.cue_bits == b.cue_bits &&
               std::equal(a.images.begin(), a.images.end(), b.images.begin(), b.images.end(),
                          [](const ImageMeta& x, const ImageMeta& y) {
                            return x.id == y.id && x.name == y.name && x.width == y.width && x.height == y.height;
                          });
      });

  m.def("_from_arrays", &from_arrays);
  m.def("_read_path", &read_path);
  m.def("_read_bytes", &read_bytes);
  m.def("_write_path", &write_path);
  m.def("_write_bytes", &write_bytes);
  m.def("_extract_paths", &extract_paths);
  m.def("_extract_arrays", &extract_arrays);
  m.def("_augment", &augment);
}

}  // namespace vpr::python

// The interface between vpr::image (image.cpp, which dlopens the module; mat.cpp) and the loadable module
// vpr_imgcodecs.so (codec_module.cpp, the only code of ours that calls OpenCV's imgcodecs and
// libjpeg). Plain C entry point; cv::Mat and std::vector cross it by pointer, which is sound because
// both sides are built together, with the same compiler and against the same libopencv_core.
// No exception crosses it: failures return nonzero with a message in `err`.
#pragma once

#include <cstddef>

extern "C" {

// Bumped whenever VprCodecs changes; the loader refuses a module of another version.
#define VPR_CODECS_ABI 2

#define VPR_DECODE_GRAY 0
#define VPR_DECODE_COLOR 1
#define VPR_DECODE_UNCHANGED 2

// A decoded image, owned by the module until release(handle) (handle is the module's cv::Mat).
struct VprDecoded {
  int width, height, channels, depth;  // depth: OpenCV's code (CV_8U 0, CV_16U 2, CV_32F 5, CV_64F 6, ...)
  std::size_t step;                    // bytes per row
  const unsigned char* data;
  void* handle;
};

struct VprCodecs {
  int abi;
  // Builds OpenCV's codec table (one PNG encode and decode); called once, under a static of ours.
  int (*warm_up)(char* err, std::size_t err_size);
  // cv::imdecode(data, IMREAD_GRAYSCALE | IMREAD_COLOR | IMREAD_UNCHANGED for mode VPR_DECODE_*).
  // 0 = decoded into *out; 1 = failed (err says why).
  int (*decode)(const unsigned char* data, std::size_t size, int mode, VprDecoded* out, char* err,
                std::size_t err_size);
  void (*release)(void* handle);
  // Decodes a JPEG with libjpeg (grey, 1/8 scale, pixels discarded) with every warning and error
  // turned into a failure. 0 = intact; 1 = damaged (libjpeg's message in err).
  int (*check_jpeg)(const unsigned char* data, std::size_t size, char* err, std::size_t err_size);
  // cv::imencode(".png", *(const cv::Mat*)mat) into *(std::vector<unsigned char>*)out. 0 = done.
  int (*encode_png)(const void* mat, void* out, char* err, std::size_t err_size);
};

// The one exported symbol of the module.
const VprCodecs* vpr_codecs(void);
typedef const VprCodecs* (*VprCodecsEntry)(void);
}

namespace vpr::image::detail {
// The module, opened once, its warm_up() run once, under a static of ours (image.hpp, "Thread
// safety"); every decode and encode goes through here. Throws IoError if it cannot be loaded.
const VprCodecs& codecs();
}  // namespace vpr::image::detail

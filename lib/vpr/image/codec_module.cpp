// The loadable module vpr_imgcodecs.so (see codec_module.hpp and image.hpp): OpenCV's imgcodecs
// and libjpeg, behind a C entry point, opened by vpr::image on the first decode or encode.
#include "codec_module.hpp"

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <exception>
#include <vector>

#include <jpeglib.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

namespace {

void set_message(char* err, std::size_t err_size, const char* text) {
  if (err_size == 0) return;
  std::snprintf(err, err_size, "%s", text);
}

int warm_up(char* err, std::size_t err_size) {
  try {
    std::vector<unsigned char> png;
    if (cv::imencode(".png", cv::Mat(1, 1, CV_8UC1, cv::Scalar(0)), png) &&
        !cv::imdecode(png, cv::IMREAD_GRAYSCALE).empty())
      return 0;
    set_message(err, err_size, "a 1 x 1 PNG round trip failed");
  } catch (const std::exception& e) {
    set_message(err, err_size, e.what());
  }
  return 1;
}

void release(void* handle) { delete static_cast<cv::Mat*>(handle); }

int decode(const unsigned char* data, std::size_t size, int mode, VprDecoded* out, char* err, std::size_t err_size) {
  try {
    const int flags = mode == VPR_DECODE_GRAY    ? cv::IMREAD_GRAYSCALE
                      : mode == VPR_DECODE_COLOR ? cv::IMREAD_COLOR
                                                 : cv::IMREAD_UNCHANGED;
    const cv::Mat buf(1, static_cast<int>(size), CV_8UC1, const_cast<unsigned char*>(data));
    cv::Mat image = cv::imdecode(buf, flags);
    if (image.empty()) {
      set_message(err, err_size, "unknown format or corrupt data");
      return 1;
    }
    auto* kept = new cv::Mat(std::move(image));
    *out = {kept->cols, kept->rows, kept->channels(), kept->depth(), kept->step[0], kept->data, kept};
    return 0;
  } catch (const std::exception& e) {
    set_message(err, err_size, e.what());
    return 1;
  }
}

// libjpeg reports through its error manager: error_exit for fatal errors (it must not return) and
// emit_message(level -1) for warnings such as "Corrupt JPEG data" and "Premature end of JPEG
// file". Both end the check with the message; nothing is printed.
struct JpegErrors {
  jpeg_error_mgr mgr;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

extern "C" void jpeg_fail(j_common_ptr cinfo) {
  auto* e = reinterpret_cast<JpegErrors*>(cinfo->err);
  (*cinfo->err->format_message)(cinfo, e->message);
  std::longjmp(e->jump, 1);
}

extern "C" void jpeg_message(j_common_ptr cinfo, int level) {
  if (level < 0) jpeg_fail(cinfo);  // a warning: the data is damaged
}

extern "C" void jpeg_silent(j_common_ptr) {}

// Plain C style (no objects with destructors) because of the longjmp.
int check_jpeg(const unsigned char* data, std::size_t size, char* err, std::size_t err_size) {
  jpeg_decompress_struct cinfo;
  JpegErrors errors;
  std::memset(&cinfo, 0, sizeof cinfo);
  cinfo.err = jpeg_std_error(&errors.mgr);
  errors.mgr.error_exit = jpeg_fail;
  errors.mgr.emit_message = jpeg_message;
  errors.mgr.output_message = jpeg_silent;
  errors.message[0] = '\0';
  if (setjmp(errors.jump)) {
    set_message(err, err_size, errors.message);
    jpeg_destroy_decompress(&cinfo);
    return 1;
  }
  jpeg_create_decompress(&cinfo);
  jpeg_mem_src(&cinfo, data, static_cast<unsigned long>(size));
  jpeg_read_header(&cinfo, TRUE);
  // The cheapest full pass: every component's data is entropy-decoded (that is where the warnings
  // come from), but the output is grey at 1/8 scale (the IDCT keeps the DC term only), without fancy
  // upsampling: about as fast as the decode itself is not.
  cinfo.out_color_space = JCS_GRAYSCALE;
  cinfo.scale_num = 1;
  cinfo.scale_denom = 8;
  cinfo.dct_method = JDCT_IFAST;
  cinfo.do_fancy_upsampling = FALSE;
  jpeg_start_decompress(&cinfo);
  {
    JSAMPARRAY row =
        (*cinfo.mem->alloc_sarray)(reinterpret_cast<j_common_ptr>(&cinfo), JPOOL_IMAGE,
                                   cinfo.output_width * static_cast<JDIMENSION>(cinfo.output_components), 1);
    while (cinfo.output_scanline < cinfo.output_height) jpeg_read_scanlines(&cinfo, row, 1);
  }
  jpeg_finish_decompress(&cinfo);
  jpeg_destroy_decompress(&cinfo);
  return 0;
}

int encode_png(const void* mat, void* out, char* err, std::size_t err_size) {
  try {
    auto& bytes = *static_cast<std::vector<unsigned char>*>(out);
    if (!cv::imencode(".png", *static_cast<const cv::Mat*>(mat), bytes)) {
      set_message(err, err_size, "OpenCV could not encode the image as PNG");
      return 1;
    }
    return 0;
  } catch (const std::exception& e) {
    set_message(err, err_size, e.what());
    return 1;
  }
}

const VprCodecs kCodecs = {VPR_CODECS_ABI, warm_up, decode, release, check_jpeg, encode_png};

}  // namespace

extern "C" __attribute__((visibility("default"))) const VprCodecs* vpr_codecs(void) { return &kCodecs; }

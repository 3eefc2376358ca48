// Loadable modules of ours (the image codecs, the PNG plot renderer): built into <build>/lib/vpr and
// installed into <libdir>/vpr, opened with dlopen on first use so that a tool pays for the shared
// libraries behind them (OpenCV's imgcodecs and imgproc) only when it decodes or draws an image.
#pragma once

#include <string>

namespace vpr::image {

// The address of `symbol` in the module file `file` (e.g. "libvpr_imgcodecs.so"), which is looked
// up, in this order: the path in the environment variable `env` (if set, only there), beside the
// running binary as in the build tree (<exe dir>/../lib/vpr), as installed relative to the binary
// (<exe dir>/<bindir-to-libdir>/vpr), at the install path, and at the build path. Modules stay
// loaded. Throws IoError naming every place tried, and the variable to set.
void* module_symbol(const std::string& file, const char* symbol, const char* env);

}  // namespace vpr::image

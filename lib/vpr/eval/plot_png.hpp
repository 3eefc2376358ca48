// The interface of the PNG plot renderer, the loadable module libvpr_plotpng.so (plot_png.cpp),
// opened by render_png() on first use. Plain C entry point; the Figure and the byte vector cross it
// by pointer (built together, same compiler); no exception crosses it.
#pragma once

#include <cstddef>

extern "C" {
// Draws *(const vpr::eval::Figure*)figure at `scale` output pixels per figure pixel (OpenCV imgproc)
// and encodes it as PNG (vpr::image::encode_png) into *(std::vector<std::uint8_t>*)out.
// 0 = done; 1 = failed, with the reason in err.
typedef int (*PlotPngEntry)(const void* figure, double scale, void* out, char* err, std::size_t err_size);
}

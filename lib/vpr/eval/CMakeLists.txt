# The PNG plots are drawn by the module libvpr_plotpng.so (plot_png.cpp: OpenCV imgproc, and
# vpr::image to encode), loaded by render_png() on first use; the library itself uses no OpenCV.
vpr_add_library(eval
  SOURCES
    ground_truth.cpp
    ranking.cpp
    merge.cpp
    metrics.cpp
    plot.cpp
  PUBLIC_DEPS vpr::core
  PRIVATE_DEPS vpr::io vpr::image
  INTERNAL_HEADERS plot_png.hpp)
set(VPR_PLOTPNG_FILE ${CMAKE_SHARED_MODULE_PREFIX}vpr_plotpng${CMAKE_SHARED_MODULE_SUFFIX})
target_compile_definitions(vpr_eval PRIVATE VPR_PLOTPNG_FILE="${VPR_PLOTPNG_FILE}")
add_dependencies(vpr_eval vpr_plotpng)

add_library(vpr_plotpng MODULE plot_png.cpp)
target_link_libraries(vpr_plotpng PRIVATE vpr_image opencv_core opencv_imgproc vpr_warnings)
set_target_properties(vpr_plotpng PROPERTIES
  PREFIX "${CMAKE_SHARED_MODULE_PREFIX}" OUTPUT_NAME vpr_plotpng
  LIBRARY_OUTPUT_DIRECTORY ${VPR_MODULES_BUILD_DIR}
  CXX_VISIBILITY_PRESET hidden)
install(TARGETS vpr_plotpng LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/vpr)

# The one image decoder (image.hpp): header, pixel-cap and damage checks here; OpenCV's imgcodecs
# and libjpeg only in the loadable module vpr_imgcodecs.so (codec_module.cpp), opened on first use so
# that the tools that never decode an image do not load imgcodecs' ~140 shared libraries.
find_package(JPEG REQUIRED)

# Where our loadable modules go (module.hpp): <build>/lib/vpr, so <exe dir>/../lib/vpr finds them from
# bin/, tests/ and bench/; installed into <libdir>/vpr.
set(VPR_MODULES_BUILD_DIR ${PROJECT_BINARY_DIR}/lib/vpr CACHE INTERNAL "")
set(VPR_MODULES_INSTALL_DIR ${CMAKE_INSTALL_FULL_LIBDIR}/vpr)
file(RELATIVE_PATH VPR_MODULES_FROM_BINDIR ${CMAKE_INSTALL_FULL_BINDIR} ${VPR_MODULES_INSTALL_DIR})
set(VPR_CODECS_FILE ${CMAKE_SHARED_MODULE_PREFIX}vpr_imgcodecs${CMAKE_SHARED_MODULE_SUFFIX})

# image.cpp and module.cpp use no OpenCV (a tool that links only them loads no OpenCV library);
# mat.cpp, the cv::Mat side, does.
vpr_add_library(image
  SOURCES image.cpp module.cpp mat.cpp
  PUBLIC_DEPS vpr::core opencv_core
  PRIVATE_DEPS ZLIB::ZLIB ${CMAKE_DL_LIBS}
  INTERNAL_HEADERS codec_module.hpp)
target_compile_definitions(vpr_image PRIVATE
  VPR_CODECS_FILE="${VPR_CODECS_FILE}"
  VPR_MODULES_BUILD_DIR="${VPR_MODULES_BUILD_DIR}"
  VPR_MODULES_INSTALL_DIR="${VPR_MODULES_INSTALL_DIR}"
  VPR_MODULES_FROM_BINDIR="${VPR_MODULES_FROM_BINDIR}")
# The tools load the module at run time: building any of them builds it.
add_dependencies(vpr_image vpr_imgcodecs)

add_library(vpr_imgcodecs MODULE codec_module.cpp)
target_link_libraries(vpr_imgcodecs PRIVATE opencv_core opencv_imgcodecs JPEG::JPEG vpr_warnings)
set_target_properties(vpr_imgcodecs PROPERTIES
  PREFIX "${CMAKE_SHARED_MODULE_PREFIX}" OUTPUT_NAME vpr_imgcodecs
  LIBRARY_OUTPUT_DIRECTORY ${VPR_MODULES_BUILD_DIR}
  CXX_VISIBILITY_PRESET hidden)
install(TARGETS vpr_imgcodecs LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/vpr)

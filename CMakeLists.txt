cmake_minimum_required(VERSION 3.25)
project(vpr VERSION 0.1.0 DESCRIPTION "Binary feature descriptors with cues for visual place recognition" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(VPR_BUILD_TESTS "Build the unit, format and CLI tests" ON)
option(VPR_BUILD_BENCHMARKS "Build the benchmarks in tests/bench" ON)
option(VPR_BUILD_LEARNERS "Build the programs that learn the committed descriptor tables (tools/learn) and their tests" ON)
option(VPR_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(VPR_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (clang; see tests/fuzz/README.md)" OFF)
# Sanitizers for every target (libraries, tools, tests, benchmarks): a comma list for
# -fsanitize=, e.g. address,undefined or thread (docs/reliability.md; `make -f Makefile.examples
# sanitize`). UBSan findings abort (-fno-sanitize-recover) so that ctest sees them as failures.
set(VPR_SANITIZE "" CACHE STRING "Sanitizers for every target: address,undefined | thread | empty")
if(VPR_SANITIZE)
  if(VPR_SANITIZE MATCHES "thread" AND VPR_SANITIZE MATCHES "address")
    message(FATAL_ERROR "VPR_SANITIZE: thread cannot be combined with address")
  endif()
  # -g1: line tables and function names, all a sanitizer's stack trace shows; full -g debug info
  # made the sanitizer builds of CI minutes slower to compile.
  add_compile_options(-fsanitize=${VPR_SANITIZE} -fno-omit-frame-pointer -g1)
  if(VPR_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=all)
  endif()
  add_link_options(-fsanitize=${VPR_SANITIZE})
endif()

# Every external dependency is found once, here.
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
if(VPR_BUILD_TESTS)
  find_package(Catch2 2.13 REQUIRED)
endif()
if(VPR_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
endif()
# The Python module `vpr` (python/, docs/python.md): on when pybind11 is found, for Debian's
# interpreter (the one with Debian's numpy and pytest) unless -DPython_EXECUTABLE= says otherwise.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python interpreter of the module vpr")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG QUIET)
option(VPR_PYTHON "Build the Python module vpr (python/, docs/python.md)" ${pybind11_FOUND})

include(GNUInstallDirs)
include(cmake/VprHelpers.cmake)

# Warnings for our own code only (an INTERFACE target linked privately).
add_library(vpr_warnings INTERFACE)
target_compile_options(vpr_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wsign-conversion -Wnon-virtual-dtor
  -Wold-style-cast -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2
  $<$<BOOL:${VPR_WARNINGS_AS_ERRORS}>:-Werror>)
install(TARGETS vpr_warnings EXPORT vprTargets)

add_subdirectory(lib)
add_subdirectory(tools)

if(VPR_BUILD_TESTS)
  include(CTest)
  enable_testing()
  add_subdirectory(tests)
endif()
# After enable_testing(): python/ registers its pytest files with ctest.
if(VPR_PYTHON)
  add_subdirectory(python)
endif()
if(VPR_BUILD_BENCHMARKS)
  add_subdirectory(tests/bench)
endif()

# Exported CMake package `vpr`: every library module (vpr::core, vpr::io, vpr::features, vpr::cues,
# vpr::segment, vpr::search, vpr::eval, vpr::cli) and vpr_warnings, as vpr_add_library installs them.
include(CMakePackageConfigHelpers)
set(VPR_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/vpr)
install(EXPORT vprTargets NAMESPACE vpr:: DESTINATION ${VPR_CMAKE_DIR} FILE vprTargets.cmake)
configure_package_config_file(cmake/vprConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/vprConfig.cmake
  INSTALL_DESTINATION ${VPR_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vprConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vprConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vprConfigVersion.cmake
  DESTINATION ${VPR_CMAKE_DIR})
install(DIRECTORY formats/ DESTINATION ${CMAKE_INSTALL_DATADIR}/vpr/formats)
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR})

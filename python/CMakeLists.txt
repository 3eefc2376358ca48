# The Python module `vpr` (docs/python.md): the package folder <build>/python/vpr holds __init__.py
# and the extension _vpr, so PYTHONPATH=<build>/python imports it; `cmake --install` puts the folder
# into VPR_PYTHON_INSTALL_DIR under the prefix.
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "VPR_PYTHON needs pybind11 (Debian: pybind11-dev python3-pybind11), or -DVPR_PYTHON=OFF")
endif()
set(VPR_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/vpr)
# Four translation units (pybind11 code compiles slowly), no LTO, -O2.
pybind11_add_module(vpr_python MODULE NO_EXTRAS src/sets.cpp src/search.cpp src/merge.cpp src/verify.cpp)
target_link_libraries(vpr_python PRIVATE vpr::io vpr::features vpr::cues vpr::search vpr::eval vpr::verify vpr_warnings)
target_compile_options(vpr_python PRIVATE -O2)
# GCC 12 flags pybind11's own inlined internals (clear_patients) with -Wnull-dereference at -O2;
# as a source option it comes after vpr_warnings' flags.
set_source_files_properties(src/sets.cpp src/search.cpp src/merge.cpp src/verify.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
set_target_properties(vpr_python PROPERTIES OUTPUT_NAME _vpr LIBRARY_OUTPUT_DIRECTORY ${VPR_PYTHON_PACKAGE_DIR})
configure_file(vpr/__init__.py ${VPR_PYTHON_PACKAGE_DIR}/__init__.py COPYONLY)

# The interpreter's site folder relative to its prefix: Debian's lib/python3.X/dist-packages (its
# scheme posix_local puts /usr/local's under local/, which the prefix already says), which its
# sys.path has under both /usr/local and /usr.
execute_process(COMMAND ${Python_EXECUTABLE} -c
  "import sysconfig; p = sysconfig.get_path('platlib', vars={'platbase': '', 'base': ''}); print((p[6:] if p.startswith('/local/') else p).lstrip('/'))"
  OUTPUT_VARIABLE vpr_site OUTPUT_STRIP_TRAILING_WHITESPACE)
set(VPR_PYTHON_INSTALL_DIR ${vpr_site} CACHE STRING "Where `cmake --install` puts the package vpr, relative to the prefix")
install(TARGETS vpr_python LIBRARY DESTINATION ${VPR_PYTHON_INSTALL_DIR}/vpr)
install(FILES vpr/__init__.py DESTINATION ${VPR_PYTHON_INSTALL_DIR}/vpr)

# The pytest files of tests/python, one ctest each, run by the interpreter CMake found.
if(VPR_BUILD_TESTS)
  file(GLOB vpr_pytests CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/python/test_*.py)
  foreach(file IN LISTS vpr_pytests)
    get_filename_component(stem ${file} NAME_WE)
    add_test(NAME python.${stem} COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${file})
    set_tests_properties(python.${stem} PROPERTIES TIMEOUT 120 ENVIRONMENT
      "PYTHONPATH=${PROJECT_BINARY_DIR}/python;VPR_BIN=${PROJECT_BINARY_DIR}/bin;VPR_SRC=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()

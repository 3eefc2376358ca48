configure_file(version.hpp.in ${PROJECT_BINARY_DIR}/generated/vpr/core/version.hpp @ONLY)

vpr_add_library(core
  SOURCES
    bits.cpp
    descriptor_set.cpp
    json_fields.cpp
    name.cpp
    params.cpp
    shard.cpp
    summary.cpp
    utc_time.cpp
    hamming.cpp
    hamming_generic.cpp
    hamming_popcnt.cpp
    hamming_avx2.cpp
    hamming_avx512.cpp
  PUBLIC_DEPS nlohmann_json::nlohmann_json
  INTERNAL_HEADERS hamming_kernels.hpp)
target_include_directories(vpr_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>)
install(FILES ${PROJECT_BINARY_DIR}/generated/vpr/core/version.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vpr/core)

include(Catch)

# Catch2's main takes long to compile: build it once.
add_library(vpr_catch_main STATIC catch_main.cpp)
target_link_libraries(vpr_catch_main PUBLIC Catch2::Catch2)

# A small library of generators shared by the tests: seeded random sets with known content.
add_library(vpr_testdata STATIC support/testdata.cpp)
target_include_directories(vpr_testdata PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(vpr_testdata PUBLIC vpr::core PRIVATE vpr_warnings)

vpr_add_test(test_core
  SOURCES unit/core/test_bits.cpp unit/core/test_descriptor_set.cpp unit/core/test_summary.cpp unit/core/test_hamming.cpp
    unit/core/test_parallel.cpp unit/core/test_params.cpp unit/core/test_number.cpp unit/core/test_name.cpp
    unit/core/test_json_fields.cpp
  DEPS vpr::core vpr_testdata)
vpr_add_test(test_io
  SOURCES unit/io/test_byte_io.cpp unit/io/test_stream.cpp unit/io/test_text.cpp unit/io/test_hdf5.cpp unit/io/test_roundtrip.cpp
  DEPS vpr::io vpr_testdata ZLIB::ZLIB HDF5::HDF5)
# Descriptor matching quality under known geometry (shared with tests/bench/bench_descriptors).
add_library(vpr_matching_eval STATIC support/matching_eval.cpp)
target_include_directories(vpr_matching_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(vpr_matching_eval PUBLIC vpr::features PRIVATE vpr_warnings)

# Descriptor records of the bundled real images (the corridor and ukbench fixtures of several tests).
add_library(vpr_real_data STATIC support/real_data.cpp)
target_include_directories(vpr_real_data PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(vpr_real_data PUBLIC vpr::core PRIVATE vpr::features vpr_warnings)
target_compile_definitions(vpr_real_data PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

vpr_add_test(test_features
  SOURCES unit/features/test_brief_freak.cpp unit/features/test_matching.cpp unit/features/test_learned.cpp
    unit/features/test_extract_images.cpp
  DEPS vpr::features vpr_testdata vpr_matching_eval Threads::Threads opencv_imgcodecs)
# The committed BRIEF table is exactly what its seeded generator (Python) makes.
add_test(NAME patterns.brief_table_reproduces COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/patterns_reproduce.sh brief)
set_tests_properties(patterns.brief_table_reproduces PROPERTIES ENVIRONMENT "VPR_SRC=${PROJECT_SOURCE_DIR}" TIMEOUT 120)
# The learned tables and models are what their learners (tools/learn) make, byte for byte; the
# learners are programs, not library code, and a build without them (the sanitizer builds) skips these.
if(VPR_BUILD_LEARNERS)
  add_test(NAME patterns.freak_table_reproduces
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/patterns_reproduce.sh freak $<TARGET_FILE:vpr-learn-freak-pairs>)
  set_tests_properties(patterns.freak_table_reproduces PROPERTIES ENVIRONMENT "VPR_SRC=${PROJECT_SOURCE_DIR}" TIMEOUT 120)
  # The full, seeded training runs of the LDAHash and BinBoost models.
  add_test(NAME models.ldahash_reproduces
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/patterns_reproduce.sh ldahash $<TARGET_FILE:vpr-learn-ldahash>)
  set_tests_properties(models.ldahash_reproduces PROPERTIES ENVIRONMENT "VPR_SRC=${PROJECT_SOURCE_DIR}" TIMEOUT 600
    PROCESSORS 2)
  add_test(NAME models.binboost_reproduces
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/patterns_reproduce.sh binboost $<TARGET_FILE:vpr-learn-binboost>)
  set_tests_properties(models.binboost_reproduces PROPERTIES ENVIRONMENT "VPR_SRC=${PROJECT_SOURCE_DIR}" TIMEOUT 900
    PROCESSORS 2)
  # The BinBoost learner on a few images (threads, options, output form).
  add_test(NAME models.binboost_learner
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/patterns_reproduce.sh binboost-small $<TARGET_FILE:vpr-learn-binboost>)
  set_tests_properties(models.binboost_learner PROPERTIES ENVIRONMENT "VPR_SRC=${PROJECT_SOURCE_DIR}" TIMEOUT 300)
endif()
vpr_add_test(test_image SOURCES unit/image/test_image.cpp DEPS vpr::image ZLIB::ZLIB Threads::Threads opencv_imgcodecs)
vpr_add_test(test_cues SOURCES unit/cues/test_cues.cpp DEPS vpr::cues vpr::features vpr_testdata vpr_real_data opencv_imgcodecs)
vpr_add_test(test_segment SOURCES unit/segment/test_segment.cpp unit/segment/test_label_maps.cpp DEPS vpr::segment vpr_testdata)
vpr_add_test(test_eval SOURCES unit/eval/test_eval.cpp unit/eval/test_merge.cpp DEPS vpr::eval vpr_testdata opencv_core opencv_imgcodecs)
vpr_add_test(test_search SOURCES unit/search/test_index.cpp unit/search/test_bf.cpp unit/search/test_protocol.cpp
  DEPS vpr::search vpr_testdata opencv_core opencv_features2d)
vpr_add_test(test_hbst SOURCES unit/search/test_hbst.cpp DEPS vpr::search vpr_testdata vpr_real_data)
vpr_add_test(test_bow SOURCES unit/search/test_bow.cpp DEPS vpr::search vpr_testdata vpr_real_data)
vpr_add_test(test_lsh SOURCES unit/search/test_lsh.cpp DEPS vpr::search vpr_testdata vpr_real_data)
vpr_add_test(test_verify SOURCES unit/verify/test_verify.cpp DEPS vpr::verify vpr_testdata vpr_real_data opencv_core)
vpr_add_test(test_mih SOURCES unit/search/test_mih.cpp DEPS vpr::search vpr_testdata vpr_real_data)
vpr_add_test(test_cli
  SOURCES unit/cli/test_tool.cpp
  DEPS vpr::cli vpr_testdata)
vpr_add_test(test_formats
  SOURCES formats/test_conformance.cpp
  DEPS vpr::io vpr_testdata)
vpr_add_test(test_index_conformance SOURCES formats/test_index_conformance.cpp DEPS vpr::search vpr_testdata)

add_subdirectory(cli)
add_subdirectory(fuzz)
add_subdirectory(package)

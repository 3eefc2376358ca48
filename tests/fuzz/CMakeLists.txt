# Fuzz targets (tests/fuzz/README.md). Always: vpr-fuzz-replay, built with the normal compiler, and one
# ctest per target that replays the committed regressions and the seed corpora through it. With
# VPR_BUILD_FUZZERS (clang; `make -f Makefile.examples fuzz` configures it): one libFuzzer executable
# per target, fuzz-<target>, in <build>/fuzz.
set(VPR_FUZZ_TARGETS stream hdf5 text index vocabulary ranking ground_truth native_ground_truth image_list image cue_spec method_spec json)
set(VPR_FUZZ_DEPS vpr::io vpr::search vpr::eval vpr::cues vpr::features vpr::image)

# Seeds beyond tests/fuzz/corpus/<target>: the format examples.
set(VPR_FUZZ_SEEDS_stream ${PROJECT_SOURCE_DIR}/formats/examples/valid ${PROJECT_SOURCE_DIR}/formats/examples/invalid)
set(VPR_FUZZ_SEEDS_hdf5 ${VPR_FUZZ_SEEDS_stream})
set(VPR_FUZZ_SEEDS_text ${VPR_FUZZ_SEEDS_stream})
set(VPR_FUZZ_SEEDS_index ${PROJECT_SOURCE_DIR}/formats/examples/index)

set(replay_sources replay_main.cpp fuzz_support.cpp)
foreach(t IN LISTS VPR_FUZZ_TARGETS)
  list(APPEND replay_sources fuzz_${t}.cpp)
endforeach()
add_executable(vpr-fuzz-replay ${replay_sources})
target_link_libraries(vpr-fuzz-replay PRIVATE ${VPR_FUZZ_DEPS} vpr_warnings)
set_target_properties(vpr-fuzz-replay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)

foreach(t IN LISTS VPR_FUZZ_TARGETS)
  set(inputs ${VPR_FUZZ_SEEDS_${t}})
  foreach(dir regressions/${t} corpus/${t})
    if(IS_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${dir})
      list(APPEND inputs ${CMAKE_CURRENT_SOURCE_DIR}/${dir})
    endif()
  endforeach()
  add_test(NAME fuzz.replay.${t} COMMAND vpr-fuzz-replay ${t} ${inputs})
  set_tests_properties(fuzz.replay.${t} PROPERTIES TIMEOUT 120)
  set(VPR_FUZZ_INPUTS_${t} ${inputs})
endforeach()

if(VPR_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang" OR NOT CMAKE_CXX_FLAGS MATCHES "fuzzer-no-link")
    message(FATAL_ERROR "VPR_BUILD_FUZZERS needs clang and CMAKE_CXX_FLAGS/CMAKE_C_FLAGS with "
                        "-fsanitize=fuzzer-no-link,address,undefined, so that the libraries are instrumented too; "
                        "`make -f Makefile.examples fuzz` configures such a build")
  endif()
  set(fuzzers)
  foreach(t IN LISTS VPR_FUZZ_TARGETS)
    add_executable(fuzz-${t} fuzz_${t}.cpp fuzz_support.cpp fuzz_main.cpp)
    target_link_libraries(fuzz-${t} PRIVATE ${VPR_FUZZ_DEPS} vpr_warnings)
    target_link_options(fuzz-${t} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz-${t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
    # The seed folders of the target, one a line, for the make rule that runs it.
    list(JOIN VPR_FUZZ_INPUTS_${t} "\n" seeds)
    file(WRITE ${PROJECT_BINARY_DIR}/fuzz/${t}.seeds "${seeds}\n")
    list(APPEND fuzzers fuzz-${t})
  endforeach()
  add_custom_target(fuzzers DEPENDS ${fuzzers})
endif()

# Benchmarks: built with the project (VPR_BUILD_BENCHMARKS), never run by ctest. Each prints its
# speed as a ratio against a peer measured in the same run (docs/design.md sec. 10).
#
# OpenCV is the peer here; it is found and linked in this directory only, so it never becomes a
# dependency of the libraries.
find_package(OpenCV REQUIRED COMPONENTS core features2d)

# bench_hamming: pairs/s of every Hamming kernel this CPU supports vs cv::BFMatcher(NORM_HAMMING).
add_executable(bench_hamming bench_hamming.cpp)
target_link_libraries(bench_hamming PRIVATE vpr::core opencv_core opencv_features2d vpr_warnings)
set_target_properties(bench_hamming PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_descriptors: matching precision of every descriptor under known geometry, as Markdown tables
# (docs/descriptors.md). It compiles the test support file itself, so it builds without VPR_BUILD_TESTS.
add_executable(bench_descriptors bench_descriptors.cpp ${PROJECT_SOURCE_DIR}/tests/support/matching_eval.cpp)
target_include_directories(bench_descriptors PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(bench_descriptors PRIVATE vpr::features opencv_core opencv_imgproc Threads::Threads vpr_warnings)
target_compile_definitions(bench_descriptors PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_descriptors PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_extract: images/s of vpr::features::Extractor per descriptor against OpenCV called directly,
# and the vpr-extract binary with -t 2 against -t 1 (it runs ${PROJECT_BINARY_DIR}/bin/vpr-extract).
add_executable(bench_extract bench_extract.cpp)
target_link_libraries(bench_extract PRIVATE vpr::features opencv_core opencv_imgcodecs opencv_features2d vpr_warnings)
target_compile_definitions(bench_extract PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VPR_EXTRACT_BIN="$<TARGET_FILE:vpr-extract>")
add_dependencies(bench_extract vpr-extract)
set_target_properties(bench_extract PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_augment: descriptors/s of the cue augmenter (vpr::cues) against the extraction of the same
# corridor images in the same run, and augment_stream through files against a plain copy.
add_executable(bench_augment bench_augment.cpp)
target_link_libraries(bench_augment PRIVATE vpr::cues vpr::features opencv_core opencv_imgcodecs vpr_warnings)
target_compile_definitions(bench_augment PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(bench_augment PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# vpr_bench_data: shared benchmark data, a KITTI-scale sequence (454 x 1000) of real ORB descriptors of
# the repository's images extended by jittered copies (bench_data.hpp).
# loop_sequence.cpp: the loop sequence of real warped images and its quality measures;
# reference_vocabulary.cpp: the DBoW2-as-described vocabulary trainer, bench_bow's quality yardstick.
add_library(vpr_bench_data STATIC bench_data.cpp loop_sequence.cpp reference_vocabulary.cpp)
target_include_directories(vpr_bench_data PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(vpr_bench_data PUBLIC vpr::features vpr::search vpr::eval opencv_imgproc PRIVATE vpr_warnings)
target_compile_definitions(vpr_bench_data PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# bench_hbst: HBST on the paper's incremental protocol at KITTI scale (ms per frame, completeness
# against a brute force in the same run, bytes per descriptor) vs the HBST library's numbers.
add_executable(bench_hbst bench_hbst.cpp)
target_link_libraries(bench_hbst PRIVATE vpr_bench_data vpr::search vpr_warnings)
set_target_properties(bench_hbst PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_bf: exact brute force on the paper's incremental protocol at KITTI scale (ms per frame, one
# and two threads, every kernel forced) vs cv::BFMatcher with crossCheck on the same frames, with
# the match counts per image asserted identical.
add_executable(bench_bf bench_bf.cpp)
target_link_libraries(bench_bf PRIVATE vpr_bench_data vpr::search opencv_core opencv_features2d vpr_warnings)
set_target_properties(bench_bf PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_lsh: multi-probe LSH on the paper's incremental protocol at KITTI scale (ms per frame,
# completeness against bf in the same run) vs OpenCV's FLANN LSH 10/20/2 rebuilt per frame.
add_executable(bench_lsh bench_lsh.cpp)
target_link_libraries(bench_lsh PRIVATE vpr_bench_data vpr::search opencv_core opencv_features2d opencv_flann vpr_warnings)
set_target_properties(bench_lsh PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_bow: bag of binary words on the paper's incremental protocol (minimum gap 24) on the loop
# sequence of real warped images: ms per frame, max F1 and recall at 100% precision with our
# vocabulary against the reference trainer's (DBoW2's algorithm as described) in the same run,
# training time on 1 and 2 threads, loading a 1M-word vocabulary; DBoW2's own figures are quoted.
add_executable(bench_bow bench_bow.cpp)
target_link_libraries(bench_bow PRIVATE vpr_bench_data vpr::search vpr_warnings)
set_target_properties(bench_bow PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# loop_sequence: writes the loop sequence's frames, image list and ground truth (loop_sequence.hpp)
# for the real tools.
add_executable(loop_sequence loop_sequence_main.cpp)
target_link_libraries(loop_sequence PRIVATE vpr_bench_data opencv_imgcodecs vpr_warnings)
set_target_properties(loop_sequence PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# scale_data: the generated database (10,000 images x 1,000 random 256-bit descriptors by default)
# and planted near-duplicate queries of the scale test, tests/bench/scale.sh, which indexes and
# queries them with the real vpr-index / vpr-query under /usr/bin/time -v (docs/performance.md).
add_executable(scale_data scale_data.cpp)
target_link_libraries(scale_data PRIVATE vpr::io vpr_bench_data vpr_warnings)
set_target_properties(scale_data PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_mih: multi-index hashing vs bf in the same run: the incremental protocol at KITTI scale and one
# query image against 10^4 .. 10^7 stored descriptors (with hbst's time and completeness), identical
# answers asserted; FAISS IndexBinaryMultiHash as a peer when libfaiss-dev is installed.
add_executable(bench_mih bench_mih.cpp)
target_link_libraries(bench_mih PRIVATE vpr_bench_data vpr::search vpr::eval vpr_warnings)
find_path(VPR_FAISS_INCLUDE faiss/IndexBinaryHash.h)
find_library(VPR_FAISS_LIBRARY faiss)
find_library(VPR_LAPACK_LIBRARY lapack)
find_library(VPR_BLAS_LIBRARY blas)
find_package(OpenMP COMPONENTS CXX)
if(VPR_FAISS_INCLUDE AND VPR_FAISS_LIBRARY AND VPR_LAPACK_LIBRARY AND VPR_BLAS_LIBRARY AND OpenMP_CXX_FOUND)
  # Debian's libfaiss is a static library: its LAPACK, BLAS and OpenMP come along.
  target_compile_definitions(bench_mih PRIVATE VPR_HAVE_FAISS)
  target_include_directories(bench_mih SYSTEM PRIVATE ${VPR_FAISS_INCLUDE})
  target_link_libraries(bench_mih PRIVATE ${VPR_FAISS_LIBRARY} ${VPR_LAPACK_LIBRARY} ${VPR_BLAS_LIBRARY}
    OpenMP::OpenMP_CXX)
else()
  message(STATUS "bench_mih: libfaiss-dev not found, the FAISS peer is left out")
endif()
set_target_properties(bench_mih PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_startup: CPU seconds per start of vpr-augment --cue kc:9x9 and vpr-evaluate (no PNG) against
# vpr-query, and vpr-extract of one image for contrast, from getrusage of the children (the aim:
# a tool pays for image decoding only when it decodes an image; target under 0.03 s).
add_executable(bench_startup bench_startup.cpp)
target_link_libraries(bench_startup PRIVATE vpr_warnings)
target_compile_definitions(bench_startup PRIVATE VPR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VPR_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
add_dependencies(bench_startup vpr-extract vpr-index vpr-query vpr-augment vpr-evaluate)
set_target_properties(bench_startup PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

# bench_verify: time per verified pair at 1000 x 1000 descriptors (vpr::verify: mutual matching
# through the kernels, then each model with USAC and RANSAC) vs cv::BFMatcher(crossCheck) plus the
# same estimator; it compiles the test data generator itself, so it builds without VPR_BUILD_TESTS.
add_executable(bench_verify bench_verify.cpp ${PROJECT_SOURCE_DIR}/tests/support/testdata.cpp)
target_include_directories(bench_verify PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_link_libraries(bench_verify PRIVATE vpr::verify vpr_bench_data opencv_core opencv_features2d vpr_warnings)
set_target_properties(bench_verify PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)

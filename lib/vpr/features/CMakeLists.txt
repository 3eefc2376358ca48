vpr_add_library(features
  SOURCES image.cpp extractor.cpp brief.cpp freak.cpp ldahash.cpp binboost.cpp warp.cpp patch_pairs.cpp
  INTERNAL_HEADERS learner.hpp model_learner.hpp
  PUBLIC_DEPS vpr::io vpr::image opencv_core opencv_imgproc opencv_features2d opencv_calib3d)

# Learns the FREAK pairs table patterns/freak_pairs_512.inc (see patterns/README.md). Not installed.
add_executable(vpr-learn-freak-pairs patterns/learn_freak_pairs.cpp)
target_link_libraries(vpr-learn-freak-pairs PRIVATE vpr_features opencv_imgcodecs vpr_warnings)
set_target_properties(vpr-learn-freak-pairs PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/patterns)

# Learn the LDAHash and BinBoost models models/*.inc (see models/README.md). Not installed.
add_executable(vpr-learn-ldahash models/learn_ldahash.cpp)
target_link_libraries(vpr-learn-ldahash PRIVATE vpr_features vpr_cli vpr_warnings)
set_target_properties(vpr-learn-ldahash PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/models)
add_executable(vpr-learn-binboost models/learn_binboost.cpp)
target_link_libraries(vpr-learn-binboost PRIVATE vpr_features vpr_cli vpr_warnings)
set_target_properties(vpr-learn-binboost PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/models)

vpr_add_library(features
  SOURCES image.cpp extractor.cpp extract_images.cpp brief.cpp freak.cpp ldahash.cpp binboost.cpp warp.cpp patch_pairs.cpp
  PUBLIC_DEPS vpr::io ${OpenCV_LIBS})

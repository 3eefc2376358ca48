vpr_add_library(features
  SOURCES image.cpp extractor.cpp extract_images.cpp brief.cpp freak.cpp ldahash.cpp binboost.cpp warp.cpp patch_pairs.cpp
  PUBLIC_DEPS vpr::io vpr::image opencv_core opencv_imgproc opencv_features2d opencv_calib3d)

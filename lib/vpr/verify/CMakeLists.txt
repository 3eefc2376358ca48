# Geometric verification: descriptor matching through the Hamming kernels (search's Metric),
# robust models through OpenCV calib3d, and the re-ranking of a ranking (eval's reader and
# QueryResult, io's descriptor readers). eval depends on core, io and image only: no cycle.
vpr_add_library(verify
  SOURCES match.cpp geometry.cpp rerank.cpp
  PUBLIC_DEPS vpr::search vpr::io vpr::eval
  PRIVATE_DEPS opencv_core opencv_calib3d)

# Geometric verification: descriptor matching through the Hamming kernels (search's Metric) and
# robust models through OpenCV calib3d.
vpr_add_library(verify
  SOURCES match.cpp geometry.cpp
  PUBLIC_DEPS vpr::search
  PRIVATE_DEPS opencv_core opencv_calib3d)

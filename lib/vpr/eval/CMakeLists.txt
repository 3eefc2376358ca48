# OpenCV draws and encodes the PNG plots (plot.cpp only; not in the public headers).
vpr_add_library(eval
  SOURCES
    ground_truth.cpp
    ranking.cpp
    metrics.cpp
    plot.cpp
  PUBLIC_DEPS vpr::core
  PRIVATE_DEPS vpr::io opencv_core opencv_imgproc opencv_imgcodecs)

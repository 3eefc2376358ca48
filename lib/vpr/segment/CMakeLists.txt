# Label maps for the semantic-label cue (docs/vpr-segment.md): a built-in colour/texture labeller and
# user-supplied ONNX networks through OpenCV's dnn module. cv::Mat is part of the interface.
vpr_add_library(segment
  SOURCES segmenter.cpp label_maps.cpp
  PUBLIC_DEPS vpr::core vpr::image opencv_core
  PRIVATE_DEPS vpr::io opencv_imgproc opencv_dnn)

# Cue specs, embeddings, cue sources and the augmenter (paper sec. III; formats/cues.md).
# Label and depth maps are decoded by vpr::image (cv::Mat stays out of the headers).
vpr_add_library(cues
  SOURCES cue_spec.cpp embedding.cpp sources.cpp augmenter.cpp
  PUBLIC_DEPS vpr::io vpr::image)

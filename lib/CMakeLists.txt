# Dependencies run one way: core <- io <- {features, cues, search, eval} <- cli <- tools; image (core
# only) is used by features, cues, segment and eval; verify (search and OpenCV calib3d) by vpr-verify.
add_subdirectory(vpr/core)
add_subdirectory(vpr/io)
add_subdirectory(vpr/image)
add_subdirectory(vpr/eval)
add_subdirectory(vpr/features)
add_subdirectory(vpr/cues)
add_subdirectory(vpr/segment)
add_subdirectory(vpr/search)
add_subdirectory(vpr/verify)
add_subdirectory(vpr/cli)

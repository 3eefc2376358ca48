vpr_add_tool(inspect SOURCES inspect/main.cpp inspect/inspect.cpp DEPS vpr::cli vpr::search)
vpr_add_tool(extract SOURCES extract/main.cpp extract/extract.cpp DEPS vpr::cli vpr::features)
vpr_add_tool(augment SOURCES augment/main.cpp augment/augment.cpp DEPS vpr::cli vpr::cues)
vpr_add_tool(groundtruth SOURCES groundtruth/main.cpp groundtruth/groundtruth.cpp DEPS vpr::cli vpr::eval)
vpr_add_tool(evaluate SOURCES evaluate/main.cpp evaluate/evaluate.cpp DEPS vpr::cli vpr::eval)
vpr_add_tool(index SOURCES index/main.cpp index/index.cpp DEPS vpr::cli vpr::search)
vpr_add_tool(query SOURCES query/main.cpp query/query.cpp DEPS vpr::cli vpr::search vpr::eval)
vpr_add_tool(verify SOURCES verify/main.cpp verify/verify.cpp DEPS vpr::cli vpr::verify vpr::eval)
vpr_add_tool(merge SOURCES merge/main.cpp merge/merge.cpp DEPS vpr::cli vpr::eval)
vpr_add_tool(segment SOURCES segment/main.cpp segment/segment.cpp DEPS vpr::cli vpr::segment vpr::features)

# vpr-slurm-sweep is a shell script: configured with the version into bin/ beside the tools.
configure_file(slurm-sweep/vpr-slurm-sweep.in ${PROJECT_BINARY_DIR}/bin/vpr-slurm-sweep @ONLY
  FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
install(PROGRAMS ${PROJECT_BINARY_DIR}/bin/vpr-slurm-sweep DESTINATION ${CMAKE_INSTALL_BINDIR})
if(VPR_BUILD_LEARNERS)
  add_subdirectory(learn)
endif()

# The programs that made the committed sampling tables and models (lib/vpr/features/patterns/README.md,
# lib/vpr/features/models/README.md): programs of the project, not library code, and not installed.
# Their tests (patterns.*, models.*) rerun them and compare with the committed tables.
foreach(learner freak-pairs ldahash binboost)
  string(REPLACE "-" "_" source ${learner})
  add_executable(vpr-learn-${learner} learn_${source}.cpp)
  target_link_libraries(vpr-learn-${learner} PRIVATE vpr_features vpr_cli vpr_warnings)
  set_target_properties(vpr-learn-${learner} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/learn)
endforeach()

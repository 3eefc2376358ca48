# End-to-end tests through the real binaries. Each case is one ctest: `bash <script> <case>` with
# the binaries' folder and the source tree in the environment.
find_program(VPR_H5PY_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)

function(vpr_cli_cases script)
  foreach(case IN LISTS ARGN)
    add_test(NAME "cli.${script}.${case}" COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${script}.sh ${case})
    set_tests_properties("cli.${script}.${case}" PROPERTIES TIMEOUT 120
      ENVIRONMENT "VPR_BIN=${PROJECT_BINARY_DIR}/bin;VPR_SRC=${PROJECT_SOURCE_DIR};VPR_PYTHON=${VPR_H5PY_PYTHON}")
  endforeach()
endfunction()

vpr_cli_cases(inspect
  help version bad_option missing_file header summary summary_json check_valid check_invalid
  dump_roundtrip from_text pipe_between_processes hdf5_from_stdin hdf5_to_stdout devices_and_fifos truncated_pipe
  atomic_output_after_kill terminal_refusal kernel_override h5py_reads h5dump_reads)
vpr_cli_cases(extract
  help bad_option missing_inputs corrupt_image list_file every_descriptor pipe_to_inspect
  deterministic_any_threads fewer_keypoints_summary history damaged_images tiny_images)
vpr_cli_cases(augment
  help bad_option missing_file pipe truncated cue_already_there summary_real label_map column_table
  deterministic_any_threads history damaged_maps)
vpr_cli_cases(evaluate help bad_option missing_file pipeline_corridor svg_parses malformed_ranking unknown_names kitti_groundtruth png_parses stdin_inputs vprbench_indices
  no_leftovers groundtruth_no_leftovers)
vpr_cli_cases(docs help_matches_docs)
if(VPR_BUILD_LEARNERS)
  vpr_cli_cases(docs learners_match_docs)
endif()
vpr_cli_cases(search
  help bad_usage corridor_end_to_end pipes_and_files_agree streams_per_query layout_mismatch corrupt_index inspect_index
  incremental seed_option train_vocabulary threads_agree mih_equals_bf)
vpr_cli_cases(verify help bad_usage corridor threads_agree errors)
vpr_cli_cases(segment help bad_usage unreadable no_leftovers builtin_maps onnx_model corridor_augment damaged_images)
vpr_cli_cases(experiments paper_rules_small kitti_incremental_synthetic)
vpr_cli_cases(slurm sweep_usage cluster_sweeps_equal_local cluster_sweep_fails)
# The cluster cases start their own one-node cluster (exit 77 = skipped where that cannot run: not
# root, no slurm packages) and take the machine's cores: one at a time.
set_tests_properties(cli.slurm.cluster_sweeps_equal_local cli.slurm.cluster_sweep_fails PROPERTIES
  TIMEOUT 300 SKIP_RETURN_CODE 77 RESOURCE_LOCK slurm_cluster)
vpr_cli_cases(signals index_shards segment single_output memory_per_output symlink_outputs)
vpr_cli_cases(shards merged_equals_unsharded merge_refusals merge_mixed_meanings shard_messages merge_memory shard_usage
              shards_all_or_nothing)
vpr_cli_cases(options unsigned_options signed_and_real_options decimal_only threads_capped thread_start_failure)
vpr_cli_cases(hostile unbounded_lines invalid_names duplicate_names rankings)
vpr_cli_cases(nesting ranking headers headers_at_limit output_growth)
vpr_cli_cases(faults
  killed_producer_descriptor_sets killed_producer_index killed_producer_text killed_real_producer kill_writer file_size_limit full_tmpfs sigpipe)

// Fuzz target 'ground_truth': the ground-truth TSV (formats/ground-truth.md sec. 2). What the reader
// accepts, written again, must read back to the same queries and labels.
#include "fuzz_target.hpp"

#include <vpr/eval/ground_truth.hpp>

namespace {

vpr::eval::GroundTruth read(vpr::fuzz::Bytes data) {
  const vpr::fuzz::MemFile file(data);
  return vpr::eval::read_ground_truth_tsv(file.path());
}

void read_only(vpr::fuzz::Bytes data) { read(data); }

}  // namespace

VPR_FUZZ_TARGET(ground_truth) {
  vpr::fuzz::check_refuses_long_line(data, &read_only, "ground_truth");
  vpr::fuzz::check_ground_truth_round_trip(read(data), "ground_truth");
}

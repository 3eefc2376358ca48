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
  const vpr::eval::GroundTruth gt = read(data);
  const std::string text = vpr::eval::ground_truth_tsv(gt);
  vpr::eval::GroundTruth back;
  try {
    back = read({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
  } catch (const vpr::Error& e) {
    vpr::fuzz::fail(std::string("target ground_truth: ground truth the reader accepted does not read back: ") + e.what());
  }
  vpr::fuzz::check(vpr::fuzz::same_ground_truth(gt, back), "target ground_truth: the round trip changed the ground truth");
}

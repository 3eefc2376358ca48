// Fuzz target 'native_ground_truth': the datasets' own ground-truth files that vpr-groundtruth reads
// (formats/ground-truth.md sec. 3: pairs, groups, Holidays, ZuBuD, KITTI poses). The first byte of
// the input picks the form, the rest is the file. What a reader accepts, written as the TSV, must
// read back to the same queries and labels; an input with a line past the limit is refused.
#include "fuzz_target.hpp"

#include <vpr/eval/ground_truth.hpp>

namespace {

vpr::eval::GroundTruth read(vpr::fuzz::Bytes data) {
  using namespace vpr::eval;
  if (data.empty()) return read_pairs(vpr::fuzz::MemFile(data).path());
  const vpr::fuzz::MemFile file(data.subspan(1));
  switch (data[0] % 5) {
    case 0:
      return read_pairs(file.path(), {"p/", ".jpg"});
    case 1:
      return read_groups(file.path());
    case 2:
      return read_holidays(file.path());
    case 3:
      return read_zubud(file.path(), 1 + data[0] / 5 % 5);
    default: {
      KittiOptions o;
      o.every = 1 + data[0] / 5 % 3;
      o.min_gap = data[0] / 15 % 4;
      o.max_distance = 5;
      return read_kitti_poses(file.path(), o);
    }
  }
}

void read_only(vpr::fuzz::Bytes data) { read(data); }

}  // namespace

VPR_FUZZ_TARGET(native_ground_truth) {
  vpr::fuzz::check_refuses_long_line(data, &read_only, "native_ground_truth");
  vpr::fuzz::check_ground_truth_round_trip(read(data), "native_ground_truth");
}

// Shared benchmark data: a sequence at the paper's KITTI scale (Schlegel & Grisetti 2019, sec. IV-D: 454 frames x
// 1000 ORB descriptors) made of real ORB descriptors of the repository's images.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include <vpr/core/descriptor_set.hpp>
#include <vpr/search/index.hpp>

namespace vpr::bench {

// A sequence at the paper's KITTI scale made of REAL ORB descriptors (vpr::features::Extractor,
// descriptor "orb", max 1000 features) of the repo's images (tests/data: corridor ref and query
// traversals, ukbench_first56, opencv_graf_homography), extended to `images` images of exactly
// `per_image` descriptors by jittered copies: frame f is a copy of real image f * R / images (R real
// images, in that order, so consecutive frames come from the same or the next real image) with 1..4
// random bits flipped per descriptor, as consecutive KITTI frames share similar descriptors. A real
// image with fewer than `per_image` keypoints is first padded with jittered copies of its own
// descriptors (keypoints copied along); one with more keeps its strongest. Deterministic for a seed;
// nothing is cached on disk (extraction takes about a second).
struct Sequence {
  vpr::Header header;
  std::vector<vpr::ImageRecord> images;
  std::vector<std::size_t> source;  // per frame: the real image it copies (frames sharing one are "easy" pairs)
};
Sequence kitti_scale_sequence(std::size_t images = 454, std::size_t per_image = 1000, std::uint64_t seed = 1);

// The same frames for database-scale runs (10^7 descriptors and more), generated on demand instead
// of held: scale_data extracts the real images once (padded to per_image with jitter from `seed`),
// for_each_frame makes frames 0 .. images - 1 as kitti_scale_sequence would (jitter from `seed`, or
// from `other_seed` when non-zero: other frames of the same places, e.g. queries) and hands each to
// `each` with its real image; `each` returns false to stop.
struct ScaleData {
  vpr::Header header;
  std::vector<vpr::ImageRecord> base;  // the real images, per_image descriptors each
  std::size_t images = 0, per_image = 0;
  std::uint64_t seed = 1;
};
ScaleData scale_data(std::size_t images, std::size_t per_image = 1000, std::uint64_t seed = 1);
void for_each_frame(const ScaleData& data, const std::function<bool(vpr::ImageRecord&&, std::size_t)>& each,
                    std::uint64_t other_seed = 0);

// Seconds spent in each step of the paper's incremental protocol, summed over frames.
struct StepTimes {
  double query = 0, add = 0, train = 0;
};
// One frame of the protocol: query `frame` against the index, then add it, then train; the time of
// each step is added to `times`. Returns the query's hits.
std::vector<vpr::search::Hit> incremental_step(vpr::search::Index& index, const vpr::ImageRecord& frame,
                                               const vpr::search::QueryOptions& options, StepTimes& times);

}  // namespace vpr::bench

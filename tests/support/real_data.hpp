// The real-image fixtures the unit tests share: descriptor records of the bundled datasets
// (tests/data, copied into the repository with their SOURCE.txt), extracted the way vpr-extract does
// by default (ORB-256, at most 1000 keypoints, strongest first).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include <vpr/core/descriptor_set.hpp>

namespace vpr::test {

// VPR_SOURCE_DIR/tests/data/<relative>.
std::string data_path(const std::string& relative);

// The header of the records below: vpr-extract's default ORB-256.
Header orb_header();

// ORB records of the images named in the image list `list` (tests/data-relative, e.g.
// "corridor/ref.txt"; names as listed, resolved against the list's folder), in list order, with ids
// 0, 1, ... and the listed names.
std::vector<ImageRecord> orb_records(const std::string& list);

// The same for image names relative to the data folder `folder` ("ukbench_first56"): records named
// as given.
std::vector<ImageRecord> orb_records(const std::string& folder, const std::vector<std::string>& names);

}  // namespace vpr::test

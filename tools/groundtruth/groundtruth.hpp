#pragma once

namespace vpr::tools {
// vpr-groundtruth: docs/vpr-groundtruth.md
int RunGroundtruth(int argc, char** argv);
}  // namespace vpr::tools

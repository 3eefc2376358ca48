#pragma once

namespace vpr::tools {
// vpr-segment: docs/vpr-segment.md
int RunSegment(int argc, char** argv);
}  // namespace vpr::tools

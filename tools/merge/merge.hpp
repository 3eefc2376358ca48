#pragma once

namespace vpr::tools {
// vpr-merge: docs/vpr-merge.md
int RunMerge(int argc, char** argv);
}  // namespace vpr::tools

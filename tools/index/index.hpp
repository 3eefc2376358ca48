#pragma once

namespace vpr::tools {
// vpr-index: docs/vpr-index.md
int RunIndex(int argc, char** argv);
}  // namespace vpr::tools

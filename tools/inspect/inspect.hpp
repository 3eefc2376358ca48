#pragma once

namespace vpr::tools {
// vpr-inspect: docs/vpr-inspect.md
int RunInspect(int argc, char** argv);
}  // namespace vpr::tools

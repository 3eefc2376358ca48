#pragma once

namespace vpr::tools {
// vpr-extract: docs/vpr-extract.md
int RunExtract(int argc, char** argv);
}  // namespace vpr::tools

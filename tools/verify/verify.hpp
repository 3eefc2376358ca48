#pragma once

namespace vpr::tools {
// vpr-verify: docs/vpr-verify.md
int RunVerify(int argc, char** argv);
}  // namespace vpr::tools

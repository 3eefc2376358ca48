#pragma once

namespace vpr::tools {
// vpr-evaluate: docs/vpr-evaluate.md
int RunEvaluate(int argc, char** argv);
}  // namespace vpr::tools

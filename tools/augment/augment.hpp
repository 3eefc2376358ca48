#pragma once

namespace vpr::tools {
// vpr-augment: docs/vpr-augment.md
int RunAugment(int argc, char** argv);
}  // namespace vpr::tools

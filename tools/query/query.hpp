#pragma once

namespace vpr::tools {
// vpr-query: docs/vpr-query.md
int RunQuery(int argc, char** argv);
}  // namespace vpr::tools

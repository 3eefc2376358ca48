// Exact brute-force search (payload formats/index.md sec. 4.1): every query
// descriptor against every database descriptor with the runtime-dispatched Hamming kernels.
#pragma once

#include <vpr/search/registry.hpp>

namespace vpr::search::bf {

// The registry entry: name "bf", no parameters; scores "mutual" (default) and "nearest".
Method method();

}  // namespace vpr::search::bf

// Multi-probe locality-sensitive hashing over sampled bit positions (Lv et al. 2007, as FLANN's LSH
// for binary codes; payload formats/index.md sec. 4.3).
#pragma once

#include <vpr/search/registry.hpp>

namespace vpr::search::lsh {

// The registry entry: name "lsh", parameters tables (1..64, default 10), key (bits per key, 1..32,
// default 20), probe (multi-probe level 0..3, default 2), seed (default 0); score "votes".
Method method();

}  // namespace vpr::search::lsh

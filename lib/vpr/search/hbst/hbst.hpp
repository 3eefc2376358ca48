// HBST: the Hamming binary search tree of Schlegel & Grisetti (RA-L 2018) as the paper uses it
// (Schlegel & Grisetti 2019, sec. IV-B; payload formats/index.md sec. 4.2).
#pragma once

#include <vpr/search/registry.hpp>

namespace vpr::search::hbst {

// The registry entry: name "hbst", parameters leaf (default 50) and delta (default 0.1).
Method method();

}  // namespace vpr::search::hbst

// The time a provenance entry records (core/descriptor_set.hpp: ProvenanceEntry::time).
#pragma once

#include <string>

namespace vpr {

// The current time in UTC as ISO 8601 to the second, e.g. "2026-12-13T09:30:00Z".
std::string utc_now();

}  // namespace vpr

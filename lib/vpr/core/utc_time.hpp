// The clocks the library and tools read: the time a provenance entry records
// (core/descriptor_set.hpp: ProvenanceEntry::time) and the elapsed seconds a ranking records.
#pragma once

#include <chrono>
#include <string>

namespace vpr {

// The current time in UTC as ISO 8601 to the second, e.g. "2026-12-13T09:30:00Z".
std::string utc_now();

// Seconds elapsed since `start` on the steady clock.
inline double seconds_since(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace vpr

// Multi-index hashing (Norouzi, Punjani and Fleet, Fast Exact Search in Hamming Space, CVPR 2012):
// exact search, the answer of bf, from substring hash tables; payload formats/index.md sec. 4.5.
#pragma once

#include <cstdint>
#include <vector>

#include <vpr/search/registry.hpp>

namespace vpr::search::mih {

// The registry entry: name "mih", parameter substrings=auto|M; scores "mutual" (default) and
// "nearest", equal to bf's.
Method method();

// The substring count `auto` picks for descriptors of `bits` bits and a database of `rows` rows.
std::uint32_t auto_substrings(std::uint32_t bits, std::uint64_t rows);

// The widths of M substrings covering `bits` bits: as equal as possible, the wider first.
std::vector<std::uint32_t> substring_widths(std::uint32_t bits, std::uint32_t m);

// Radii r_i (-1: the substring is not probed) with sum(r_i + 1) = threshold + 1 > threshold, shared
// out as evenly as the widths allow (the wider substrings take the larger radii), each at most its
// width.
std::vector<int> substring_radii(const std::vector<std::uint32_t>& widths, std::uint32_t threshold);

}  // namespace vpr::search::mih

// vpr-extract's work on a list of images (docs/vpr-extract.md): which images are readable (for
// --skip-unreadable, whose list goes into the header before any record), and the records of the
// readable ones, extracted in parallel and written in input order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <vpr/core/progress.hpp>
#include <vpr/features/extractor.hpp>
#include <vpr/features/image.hpp>
#include <vpr/io/descriptor_io.hpp>

namespace vpr::features {

struct Unreadable {
  std::string name;   // the image's name
  std::string error;  // why it cannot be read (names the file)
};

struct Readable {
  std::vector<std::size_t> positions;  // of the readable entries, in input order
  std::vector<Unreadable> unreadable;  // the others, in input order
};

// Decodes every entry once under `limits` (in parallel, keeping nothing). progress counts entries.
Readable find_readable(const std::vector<ImageEntry>& entries, const image::Limits& limits, unsigned threads,
                       const ProgressFn& progress = {});

struct ExtractStats {
  std::size_t images = 0;
  std::uint64_t descriptors = 0;
  std::size_t short_images = 0;  // with fewer than the extractor's max_features keypoints
  std::size_t fewest = 0;        // keypoints of the image with the fewest (0 without images)
};

// The records of entries[positions[k]] for every k, in that order: id = the position in the input
// (an image keeps its id whether or not others are skipped), name = the entry's name. Written to
// `writer` (not finished here). Images are decoded under `limits`. progress counts images.
ExtractStats extract_images(const std::vector<ImageEntry>& entries, const std::vector<std::size_t>& positions,
                            const image::Limits& limits, const Extractor& extractor, io::DescriptorWriter& writer,
                            unsigned threads, const ProgressFn& progress = {});

}  // namespace vpr::features

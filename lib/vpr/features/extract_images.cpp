// Implements extract_images.hpp.
#include <vpr/features/extract_images.hpp>

#include <algorithm>
#include <limits>
#include <optional>

#include <vpr/core/error.hpp>
#include <vpr/core/parallel.hpp>

namespace vpr::features {

Readable find_readable(const std::vector<ImageEntry>& entries, const image::Limits& limits, unsigned threads,
                       const ProgressFn& progress) {
  Readable out;
  parallel_ordered<std::optional<Unreadable>>(
      entries.size(), threads, 0,
      [&](std::size_t i) -> std::optional<Unreadable> {
        try {
          load_gray(entries[i].path, limits);
          return std::nullopt;
        } catch (const Error& e) {
          return Unreadable{entries[i].name, e.what()};
        }
      },
      [&](std::size_t i, std::optional<Unreadable>&& u) {
        if (u)
          out.unreadable.push_back(std::move(*u));
        else
          out.positions.push_back(i);
        if (progress) progress(i + 1, entries.size());
      });
  return out;
}

ExtractStats extract_images(const std::vector<ImageEntry>& entries, const std::vector<std::size_t>& positions,
                            const image::Limits& limits, const Extractor& extractor, io::DescriptorWriter& writer,
                            unsigned threads, const ProgressFn& progress) {
  ExtractStats stats;
  std::size_t fewest = std::numeric_limits<std::size_t>::max();
  parallel_ordered<ImageRecord>(
      positions.size(), threads, 0,
      [&](std::size_t k) {
        const auto& entry = entries[positions[k]];
        ImageRecord r = extractor.extract(load_gray(entry.path, limits));
        r.id = positions[k];
        r.name = entry.name;
        return r;
      },
      [&](std::size_t k, ImageRecord&& r) {
        writer.write(r);
        ++stats.images;
        stats.descriptors += r.size();
        if (r.size() < extractor.max_features()) ++stats.short_images;
        fewest = std::min(fewest, r.size());
        if (progress) progress(k + 1, positions.size());
      });
  stats.fewest = stats.images > 0 ? fewest : 0;
  return stats;
}

}  // namespace vpr::features

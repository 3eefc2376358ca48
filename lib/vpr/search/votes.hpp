// Votes of the query descriptors of one query for database images: a query descriptor votes at most
// once per image, and an image's score is its votes / the number of query descriptors (the paper's
// HBST and LSH scores). Meant to live in thread_local scratch and be reused across queries: start()
// clears only the images the previous query voted for, so a query costs what it touches.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <vpr/search/index.hpp>

namespace vpr::search {

class ImageVotes {
 public:
  // Begins a query over `images` database images: no votes.
  void start(std::size_t images) {
    for (std::uint32_t img : voted_) count_[img] = 0;
    voted_.clear();
    if (count_.size() < images) {
      count_.resize(images, 0);
      stamp_.resize(images, 0);
    }
  }
  // Begins the votes of the next query descriptor.
  void next_descriptor() { ++clock_; }
  // The current query descriptor votes for `image` (a repeated vote counts once).
  void vote(std::uint32_t image) {
    if (stamp_[image] == clock_) return;
    stamp_[image] = clock_;
    if (count_[image]++ == 0) voted_.push_back(image);
  }
  // Every image with a vote, score = votes / query_descriptors, in voting order.
  std::vector<Hit> hits(std::size_t query_descriptors) const {
    std::vector<Hit> out;
    out.reserve(voted_.size());
    for (std::uint32_t img : voted_)
      out.push_back({img, static_cast<double>(count_[img]) / static_cast<double>(query_descriptors), count_[img]});
    return out;
  }

 private:
  std::vector<std::uint32_t> count_;  // per image: votes of this query
  std::vector<std::uint64_t> stamp_;  // per image: the clock of the last descriptor that voted (64 bits never wrap)
  std::vector<std::uint32_t> voted_;  // images with a vote
  std::uint64_t clock_ = 0;
};

}  // namespace vpr::search

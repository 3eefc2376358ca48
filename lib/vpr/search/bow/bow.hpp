// Bag of binary words (Galvez-Lopez & Tardos 2012, DBoW2) as the paper uses it (REFERENCE.md sec. 3):
// a vocabulary tree (vocabulary.hpp), tf-idf vectors, an inverted index for the vocabulary score and
// a direct index for the paper's feature-association re-scoring. Payload formats/index.md sec. 4.4.
#pragma once

#include <vpr/core/progress.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::search::bow {

// The registry entry: name "bow", parameters k, levels, weighting, scoring, direct, vocabulary, seed.
Method method();

// Threads and progress callback for the vocabulary training a bow index runs in train(); does
// nothing for an index of another method.
void configure_training(Index& index, unsigned threads, ProgressFn progress);

}  // namespace vpr::search::bow

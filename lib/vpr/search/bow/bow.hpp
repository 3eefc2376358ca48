// Bag of binary words (Galvez-Lopez & Tardos 2012, DBoW2) as the paper uses it (Schlegel & Grisetti 2019, sec. IV-B):
// a vocabulary tree (vocabulary.hpp), tf-idf vectors, an inverted index for the vocabulary score and
// a direct index for the paper's feature-association re-scoring. Payload formats/index.md sec. 4.4.
#pragma once

#include <vpr/search/bow/vocabulary.hpp>
#include <vpr/search/registry.hpp>

namespace vpr::search::bow {

// The registry entry: name "bow", parameters k, levels, weighting, scoring, direct, vocabulary, seed.
Method method();

// The vocabulary training options of complete, checked bow parameters (k, levels, weighting, scoring,
// seed): what the index trains with and what vpr-index --train-vocabulary trains.
TrainOptions train_options(const nlohmann::json& params, unsigned threads = 1, ProgressFn progress = {});

}  // namespace vpr::search::bow

// The frozen networks under a generator's training, with random parameters, saved as their
// trainers would save them: an autoencoder (`coamd train ae`) and a recognizer whose text tower
// conditions the generator (`coamd train recognizer`), with the statistics (and the recognizer's
// vocabulary) of the dataset at `data_dir`. Each returns `path`.
#pragma once

#include <cstdint>
#include <string>

namespace coamd::test {

std::string save_random_autoencoder(const std::string& data_dir, const std::string& path, uint64_t seed,
                                    const std::string& preset = "tiny");
std::string save_random_recognizer(const std::string& data_dir, const std::string& path,
                                   const std::string& preset = "tiny");

}  // namespace coamd::test

// The whole autoencoder (models/autoencoder.h) in double precision on the host: forward, the
// three-stream loss and every parameter gradient, with the device's dropout masks (same Philox
// stream and offsets). Slow loops: for small configurations in tests.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "models/autoencoder.h"
#include "ref/ref.h"

namespace coamd::ref {

struct AeResult {
  double loss_joint = 0, loss_bone = 0, loss_motion = 0;
  Vec z, y;                            // [B, T/4, D], [B, T, 66]
  std::map<std::string, Vec> grads;    // d total loss / d parameter, by parameter name
  double total() const { return loss_joint + loss_bone + loss_motion; }
};

// params maps every "<conv>.weight" / "<conv>.bias" of models::ae_convs(config) to its values;
// x is [batch, frames, 66]. with_grads = false skips the backward pass.
AeResult autoencoder_forward_backward(const models::AeConfig& config,
                                      const std::map<std::string, Vec>& params, const Vec& x,
                                      const std::vector<int>& lengths, int batch, int frames,
                                      bool train, uint64_t dropout_seed, bool with_grads = true);

}  // namespace coamd::ref

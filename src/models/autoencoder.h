// CoAMD's multi-modal motion autoencoder (model-spec §2, paper §3.2). Three Conv1d stems embed
// the joint, bone and motion streams of the normalised poses x [B, T, 66]; their average goes
// through ReLU, two down blocks (Conv1d k4 s2 + Resnet1D) and a k3 conv to the latent
// z [B, T/4, D]. The decoder (conv k3, ReLU, two up blocks of Resnet1D + nearest x2 + conv k3,
// conv k3, ReLU, conv k3) returns joints only; the loss re-derives their bones and motion.
// llm.c layout: parameters in one ParamStore, activations and their gradients in arenas sized
// from (B, T); forward and backward are explicit passes over the layer list.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "ops/conv1d.h"
#include "ops/loss.h"
#include "runtime/context.h"

namespace coamd::models {

struct AeConfig {
  int width = 512;      // W: channels of every hidden conv
  int latent = 512;     // D: latent channels
  int joints = 22;      // input is joints * 3 wide
  int depth = 3;        // residual blocks per Resnet1D
  int dilation_growth = 3;  // dilations growth^(depth-1) .. 1 (the reference lists them reversed)
  float dropout = 0.2f;     // inside each residual block
  std::string skeleton = "smpl22";  // data::skeleton_by_name: the bone pairs
  // Per-stream reconstruction loss: the paper's eq. 2 is L1 (the default); the released code uses
  // SmoothL1 with beta 1 ("smooth_l1").
  std::string loss = "l1";

  ops::Regression loss_kind() const;  // Status::invalid_argument for an unknown name

  int dims() const { return joints * 3; }
  // "tiny" (W = D = 64), "small" (256), "paper" (512); Status::invalid_argument otherwise.
  static AeConfig preset(const std::string& name);
  std::string to_json() const;
  // Missing keys keep their defaults; Status::format_error on malformed JSON.
  static AeConfig from_json(const std::string& json);
};

// One convolution of the network; its parameters are "<name>.weight" [out, kernel, in] and
// "<name>.bias" [out].
struct AeConv {
  std::string name;
  int channels_in, channels_out, kernel, stride = 1, padding = 0, dilation = 1;
  int length_div = 1;  // its input has T / length_div frames
  ops::Conv1dShape shape(int batch, int frames) const {
    return {batch, frames / length_div, channels_in, channels_out, kernel, stride, padding, dilation};
  }
};

// Every convolution in forward order (encoder then decoder).
std::vector<AeConv> ae_convs(const AeConfig& config);
// Dilations of the residual blocks of one Resnet1D, in order (9, 3, 1 for the paper).
std::vector<int> ae_dilations(const AeConfig& config);
// Residual blocks are numbered in forward order over the whole network (encoder first); block r
// draws its dropout mask from Philox offset r * 2^40 of the step's seed, so the encoder and the
// decoder run separately draw the same masks as one forward pass.
inline uint64_t ae_dropout_offset(int block) { return static_cast<uint64_t>(block) << 40; }

// The three terms of the loss, each a SmoothL1 (beta 1) mean over the valid frames.
struct AeLoss {
  float joint = 0, bone = 0, motion = 0;
  float total() const { return joint + bone + motion; }
};

class Autoencoder {
 public:
  // Declares and allocates the parameters, initialised like PyTorch's Conv1d default
  // (U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases), deterministic in `seed`.
  Autoencoder(Context& ctx, const AeConfig& config, uint64_t seed);
  ~Autoencoder();
  Autoencoder(const Autoencoder&) = delete;
  Autoencoder& operator=(const Autoencoder&) = delete;

  const AeConfig& config() const { return config_; }
  ParamStore& params() { return params_; }
  const ParamStore& params() const { return params_; }

  // Sizes the activation arenas for batch x frames (frames a multiple of 4); a no-op when the
  // size is unchanged. The passes below call it themselves.
  void prepare(int batch, int frames);
  int batch() const { return batch_; }
  int frames() const { return frames_; }

  // x [B, T, 66] normalised poses with zeros on padding; lengths[b] <= T valid frames per
  // sequence. Dropout is active when `train` (masks from dropout_seed). Returns z [B, T/4, D],
  // a view into the arena valid until the next pass.
  Tensor encode_forward(const Tensor& x, const std::vector<int>& lengths, bool train,
                        uint64_t dropout_seed);
  // z [B, T/4, D] (any tensor, e.g. from the generator) -> joints [B, T, 66] (arena view).
  Tensor decode_forward(const Tensor& z, bool train, uint64_t dropout_seed);
  // encode + decode + the three-stream loss against x. Synchronises to read the loss.
  AeLoss forward(const Tensor& x, const std::vector<int>& lengths, bool train, uint64_t dropout_seed);
  // forward() without the read (no host synchronisation): the loss terms stay on the device in
  // loss_terms() (joint, bone, motion; each [1]) until the next forward.
  void forward_enqueue(const Tensor& x, const std::vector<int>& lengths, bool train,
                       uint64_t dropout_seed);
  std::array<Tensor, 3> loss_terms() const;
  // Gradients of forward()'s total loss, accumulated (+=) into params().grads; call after forward
  // with the same arguments still alive.
  void backward();
  // d_y [B, T, 66] -> the gradient of z (overwritten, arena view) and the decoder's parameter
  // gradients (+=); after decode_forward.
  Tensor decode_backward(const Tensor& d_y);
  // d_z -> encoder parameter gradients (+=); after encode_forward.
  void encode_backward(const Tensor& d_z);

  struct Impl;  // arenas and named activations (autoencoder.cpp)

 private:
  Context& ctx_;
  AeConfig config_;
  ParamStore params_;
  int batch_ = 0, frames_ = 0;
  std::unique_ptr<Impl> impl_;
};

}  // namespace coamd::models

#pragma once
// Our state-dict keys against the released PyTorch codes' (FACTS.md 1, 3).
//
// Our registered names were chosen equal to the released ones, so the table is
// mostly the identity. The rules (ours -> released):
//
//  | ours                              | kRafare (zhuhao-nju/rafare PIFUNet     | kPifu (shunsukesaito/PIFu HGPIFuNet) | note |
//  |                                   |  model_state_dict)                     |                                      |      |
//  |-----------------------------------|----------------------------------------|--------------------------------------|------|
//  | backbone.<k>                      | backbone.<k>                           | image_filter.<k>                     | HGFilter: conv1, bn1, conv2..4, m<i>.b1_<L>/b2_<L>/b2_plus_1/b3_<L>, top_m_<i>, conv_last<i>, bn_end<i>, l<i>, bl<i>, al<i>; EqualConv: conv1, bn1, conv2..4 |
//  | head.filters.<i>.{weight,bias}    | head.filters.<i>.*                     | -                                    | RAFaRe SDF head (PIFuhd_Surface_Head, norm None: no head.norms.*); weight [out, in, 1] as Conv1d, no reshape |
//  | head.conv<i>.{weight,bias}        | head.conv<i>.*                         | surface_classifier.conv<i>.*         | occupancy head (RAFaRe SurfaceHead / PIFu SurfaceClassifier) |
//  | <block>.downsample.0.<p>          | <block>.downsample.0.<p> AND <block>.bn4.<p> | same under image_filter.        | alias: the released ConvBlock's bn4 IS downsample.0 (one tensor, two keys); on import the two must agree |
//  | (none)                            | <block>.bn4.<p> of blocks with in == out, and of every EqualConvBlock | same | released-only, never used in forward: import ignores (listed), export writes weight 1, bias 0 (running stats 0 / 1, batch norm) |
//
//  <block> is any ConvBlock (conv2..4, top_m_<i>, m<i>.b*_<L>); <p> weight,
//  bias (+ running_mean, running_var, num_batches_tracked with batch norm).
//  The released DepthNormalizer (`depth` / `normalizer`) has no parameters.
//  Parameter-only differences: only the bn4 rows above; shapes are equal.
#include <string>
#include <utility>
#include <vector>

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>

namespace rafare::models {

enum class ReleasedCode { kRafare, kPifu };

struct KeyRow {
  std::string ours;      // our state-dict key; empty for a released-only key
  std::string released;  // the released key
  std::string note;      // "" (same tensor), "alias ...", or "unused in released code ..."
};

// Every row for `model` (a BaseSdfNet, FineSdfNet or OccupancyNet, or any
// module made of our blocks), in our state-dict order, each block's bn4 rows
// with the block. Each of our keys appears once as a plain row, plus once more
// for each alias.
std::vector<KeyRow> released_key_table(const torch::nn::Module& model, ReleasedCode code);

using NamedTensors = std::vector<std::pair<std::string, at::Tensor>>;

// Our parameters and buffers under the released keys (aliases duplicated,
// released-only norms with their defaults on our device and dtype): a dict the
// released module's load_state_dict(strict=True) accepts. Tensors are detached
// (they share storage with the model's except the made-up defaults).
NamedTensors to_released_state_dict(const torch::nn::Module& model, ReleasedCode code);

struct ReleasedImport {
  std::vector<std::string> missing;     // our keys without a released tensor (left unchanged)
  std::vector<std::string> unexpected;  // released keys in no row of the table
  std::vector<std::string> ignored;     // released-only keys (unused bn4) found and skipped
};

// Copies released tensors into `model` through the table (to the model's
// device and dtype). A shape mismatch throws rafare::Error naming both keys and
// both shapes; an alias pair that disagrees throws naming both keys.
ReleasedImport load_released_state_dict(torch::nn::Module& model, const NamedTensors& released, ReleasedCode code);

}  // namespace rafare::models

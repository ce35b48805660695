#pragma once
// The one precompiled header of every torch translation unit: narrow headers,
// never <torch/torch.h> (15-20 s and ~1 GB per unit).
#include <ATen/core/Tensor.h>
#include <torch/types.h>
#include <torch/data.h>
#include <torch/nn/module.h>

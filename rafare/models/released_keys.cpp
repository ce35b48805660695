#include "rafare/models/released_keys.h"

#include <ATen/ops/ones.h>
#include <ATen/ops/zeros.h>
#include <torch/types.h>

#include <map>
#include <set>
#include <sstream>

#include "rafare/core/error.h"
#include "rafare/nn/conv_block.h"
#include "rafare/nn/tensor_shape.h"

namespace rafare::models {
using nn::shape_of;

namespace {


bool starts_with(const std::string& s, const std::string& p) { return s.compare(0, p.size(), p) == 0; }

std::string to_released(const std::string& ours, ReleasedCode code) {
  if (code == ReleasedCode::kRafare) return ours;
  if (starts_with(ours, "backbone.")) return "image_filter." + ours.substr(9);
  if (starts_with(ours, "head.")) return "surface_classifier." + ours.substr(5);
  return ours;
}

std::string join(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

// A row plus, for released-only rows, the default tensor export writes.
struct Row {
  KeyRow key;
  at::Tensor fallback;
};

std::vector<Row> rows_of(const torch::nn::Module& model, ReleasedCode code) {
  std::vector<Row> rows;
  const auto own = [&](const torch::nn::Module& m, const std::string& prefix) {
    for (const auto& p : m.named_parameters(false))
      rows.push_back({{join(prefix, p.key()), to_released(join(prefix, p.key()), code), ""}, {}});
    for (const auto& b : m.named_buffers(false))
      rows.push_back({{join(prefix, b.key()), to_released(join(prefix, b.key()), code), ""}, {}});
  };
  own(model, "");
  for (const auto& item : model.named_modules("", /*include_self=*/false)) {
    const std::string& name = item.key();
    const torch::nn::Module& m = *item.value();
    own(m, name);
    const auto* block = m.as<nn::ConvBlock>();
    if (!block) continue;
    const std::string bn4 = join(name, "bn4");
    if (block->has_downsample()) {
      // The released bn4 is downsample.0 itself: the same tensor under a second key.
      const auto& norm = *block->downsample->ptr(0);
      for (const auto& p : norm.named_parameters(false))
        rows.push_back({{join(name, "downsample.0." + p.key()), to_released(bn4 + "." + p.key(), code),
                         "alias: released bn4 is downsample.0"},
                        {}});
      for (const auto& b : norm.named_buffers(false))
        rows.push_back({{join(name, "downsample.0." + b.key()), to_released(bn4 + "." + b.key(), code),
                         "alias: released bn4 is downsample.0"},
                        {}});
    } else {
      const auto& o = block->options;
      const at::Tensor ref = block->conv1->weight;
      const auto opts = ref.options().requires_grad(false);
      const int64_t c = o.in_channels();
      const std::string why = o.residual() ? "unused in released code (ConvBlock with in == out): bn4"
                                           : "unused in released code (EqualConvBlock has no residual): bn4";
      rows.push_back({{"", to_released(bn4 + ".weight", code), why}, at::ones({c}, opts)});
      rows.push_back({{"", to_released(bn4 + ".bias", code), why}, at::zeros({c}, opts)});
      if (o.norm() == nn::NormType::kBatch) {
        rows.push_back({{"", to_released(bn4 + ".running_mean", code), why}, at::zeros({c}, opts)});
        rows.push_back({{"", to_released(bn4 + ".running_var", code), why}, at::ones({c}, opts)});
        rows.push_back({{"", to_released(bn4 + ".num_batches_tracked", code), why},
                        at::zeros({}, opts.dtype(at::kLong))});
      }
    }
  }
  return rows;
}

std::map<std::string, at::Tensor> our_tensors(const torch::nn::Module& model) {
  std::map<std::string, at::Tensor> t;
  for (const auto& p : model.named_parameters(true)) t[p.key()] = p.value();
  for (const auto& b : model.named_buffers(true)) t[b.key()] = b.value();
  return t;
}

}  // namespace

std::vector<KeyRow> released_key_table(const torch::nn::Module& model, ReleasedCode code) {
  std::vector<KeyRow> out;
  for (auto& r : rows_of(model, code)) out.push_back(std::move(r.key));
  return out;
}

NamedTensors to_released_state_dict(const torch::nn::Module& model, ReleasedCode code) {
  const auto ours = our_tensors(model);
  NamedTensors out;
  for (const auto& r : rows_of(model, code)) {
    if (r.key.ours.empty())
      out.emplace_back(r.key.released, r.fallback);
    else
      out.emplace_back(r.key.released, ours.at(r.key.ours).detach());
  }
  return out;
}

ReleasedImport load_released_state_dict(torch::nn::Module& model, const NamedTensors& released, ReleasedCode code) {
  std::map<std::string, at::Tensor> given(released.begin(), released.end());
  const auto ours = our_tensors(model);
  std::set<std::string> known, loaded;
  std::map<std::string, std::string> first_source;  // our key -> released key it was loaded from
  ReleasedImport report;
  torch::NoGradGuard no_grad;
  for (const auto& r : rows_of(model, code)) {
    known.insert(r.key.released);
    const auto it = given.find(r.key.released);
    if (r.key.ours.empty()) {
      if (it != given.end()) report.ignored.push_back(r.key.released);
      continue;
    }
    if (it == given.end()) continue;
    at::Tensor dst = ours.at(r.key.ours);
    const at::Tensor& src = it->second;
    if (src.sizes() != dst.sizes())
      throw Error("released key '" + r.key.released + "' has shape " + shape_of(src) + " but our '" + r.key.ours +
                  "' has shape " + shape_of(dst));
    const at::Tensor value = src.to(dst.device(), dst.scalar_type());
    if (loaded.count(r.key.ours)) {
      if (!value.equal(dst))
        throw Error("released keys '" + first_source[r.key.ours] + "' and '" + r.key.released +
                    "' are one tensor (" + r.key.note + ") but differ");
      continue;
    }
    dst.copy_(value);
    loaded.insert(r.key.ours);
    first_source[r.key.ours] = r.key.released;
  }
  for (const auto& kv : ours)
    if (!loaded.count(kv.first)) report.missing.push_back(kv.first);
  for (const auto& kv : released)
    if (!known.count(kv.first)) report.unexpected.push_back(kv.first);
  return report;
}

}  // namespace rafare::models

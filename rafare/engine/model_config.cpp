#include "rafare/engine/model_config.h"

#include "rafare/core/config.h"
#include "rafare/core/error.h"

namespace rafare {
namespace {

std::vector<int64_t> head_channels(int64_t features, const std::vector<int64_t>& hidden) {
  std::vector<int64_t> c{features + 1};  // + the depth channel
  c.insert(c.end(), hidden.begin(), hidden.end());
  c.push_back(1);
  return c;
}

void check_groups(int64_t channels, int64_t groups, const std::string& key, const std::string& what) {
  if (channels % groups != 0 || (channels / 2) % groups != 0 || (channels / 4) % groups != 0)
    throw Error(key + " = " + std::to_string(groups) + " must divide " + what + " = " + std::to_string(channels) +
                " and its halves and quarters (ConvBlock widths)");
}

// The raw input re-enters before every layer from the third on (2, 3, 4 for
// the paper's five layers), whatever the head's depth.
std::vector<int64_t> res_layers(const std::vector<int64_t>& channels) {
  std::vector<int64_t> r;
  for (int64_t l = 2; l + 1 < static_cast<int64_t>(channels.size()); ++l) r.push_back(l);
  return r;
}

nn::SdfMlpOptions sdf_head(int64_t features, const std::vector<int64_t>& hidden) {
  const auto c = head_channels(features, hidden);
  return nn::SdfMlpOptions().filter_channels(c).res_layers(res_layers(c));
}

}  // namespace

ModelConfig model_config_from(const Config& c) {
  ModelConfig m;
  m.type = c.get_string("model.type");
  const int64_t bf = c.get_int("model.base.features"), groups = c.get_int("model.base.norm_groups");
  check_groups(bf, groups, "model.base.norm_groups", "model.base.features");
  check_groups(c.get_int("model.base.mid_channels"), groups, "model.base.norm_groups", "model.base.mid_channels");
  nn::HGFilterOptions hg;
  hg.num_stacks(c.get_int("model.base.num_stacks"))
      .hg_depth(c.get_int("model.base.hg_depth"))
      .stem_channels(c.get_int("model.base.stem_channels"))
      .mid_channels(c.get_int("model.base.mid_channels"))
      .features(bf)
      .hourglass_dim(bf)
      .norm_groups(groups)
      .down(c.get_string("model.base.down") == "none" ? nn::HGDown::kNone : nn::HGDown::kAvgPool);
  const int64_t base_downsample = c.get_int("model.base.input_downsample");
  const int64_t base_div = base_downsample * hg.stride() << hg.hg_depth(), res = c.get_int("data.resolution");
  if (res % base_div != 0)
    throw Error("data.resolution = " + std::to_string(res) + " must be divisible by model.base.input_downsample (" +
                std::to_string(base_downsample) + ") x the stem's stride (" + std::to_string(hg.stride()) +
                ", model.base.down) x 2^model.base.hg_depth (" + std::to_string(int64_t(1) << hg.hg_depth()) +
                ") = " + std::to_string(base_div));
  const nn::PixelQueryOptions query = nn::PixelQueryOptions().interpolation(
      c.get_string("model.interpolation") == "bicubic" ? nn::FeatureInterpolation::kBicubic
                                                        : nn::FeatureInterpolation::kBilinear);
  nn::PixelQueryOptions base_query = query;
  if (c.get_string("model.base.blend") == "predictions") {
    if (query.interpolation() != nn::FeatureInterpolation::kBilinear)
      throw Error("model.base.blend = predictions needs model.interpolation = bilinear, got " +
                  c.get_string("model.interpolation"));
    base_query.blend(nn::QueryBlend::kPredictions);
  }
  const int64_t blur = c.get_int("model.base.feature_blur"), code = c.get_int("model.base.global_code");
  m.base.backbone(hg)
      .head(sdf_head(bf + code, c.get_int_list("model.base.mlp")))
      .query(base_query)
      .input_downsample(base_downsample)
      .feature_blur(blur)
      .global_code(code);
  m.occupancy.backbone(hg)
      .head(nn::SdfMlpOptions::pifu_occupancy(head_channels(bf + code, c.get_int_list("model.base.mlp"))))
      .query(base_query)
      .input_downsample(base_downsample)
      .feature_blur(blur)
      .global_code(code);

  const int64_t ff = c.get_int("model.fine.features"), fgroups = c.get_int("model.fine.norm_groups");
  check_groups(ff, fgroups, "model.fine.norm_groups", "model.fine.features");
  check_groups(c.get_int("model.fine.mid_channels"), fgroups, "model.fine.norm_groups", "model.fine.mid_channels");
  m.fine.backbone(nn::EqualConvOptions()
                      .stem_channels(c.get_int("model.fine.stem_channels"))
                      .mid_channels(c.get_int("model.fine.mid_channels"))
                      .features(ff)
                      .norm_groups(fgroups))
      .head(sdf_head(ff, c.get_int_list("model.fine.mlp")))
      .query(query);

  m.hierarchy.box_size(c.get_int("model.box_size"))
      .fine_target(c.get_string("model.fine_target") == "paper" ? models::FineTarget::kPaperHighPass
                                                                 : models::FineTarget::kReleasedResidual);

  m.normal_net.ngf(c.get_int("model.normals.ngf"))
      .n_downsample_global(c.get_int("model.normals.n_downsample_global"))
      .n_blocks_global(c.get_int("model.normals.n_blocks_global"))
      .n_blocks_local(c.get_int("model.normals.n_blocks_local"))
      .seed(static_cast<uint64_t>(c.get_int("runtime.seed")));
  m.discriminator.ndf(c.get_int("model.normals.ndf"))
      .num_D(c.get_int("model.normals.num_d"))
      .n_layers(c.get_int("model.normals.n_layers_d"))
      .seed(static_cast<uint64_t>(c.get_int("runtime.seed")) + 1);
  m.normal_resolution = c.get_int("model.normals.resolution");
  m.lambda_feat = c.get_float("model.normals.lambda_feat");
  m.normals_gan = c.get_bool("model.normals.gan");
  m.lambda_l1 = c.get_float("model.normals.lambda_l1");
  m.lambda_vgg = c.get_float("model.normals.lambda_vgg");
  m.vgg_weights = c.get_string("model.normals.vgg_weights");
  if (m.lambda_vgg > 0 && m.vgg_weights.empty())
    throw Error("model.normals.lambda_vgg = " + std::to_string(m.lambda_vgg) +
                " needs model.normals.vgg_weights (a torchvision VGG19 state dict file; nothing is downloaded)");
  m.carving.kernel(c.get_string("model.carving.kernel") == "sobel" ? models::CarvingKernel::kSobel7
                                                                    : models::CarvingKernel::kSignRamp7)
      .gain(c.get_float("model.carving.gain"))
      .erosion_radius(c.get_float("model.carving.erosion_radius"))
      .blur_radius(c.get_float("model.carving.blur_radius"))
      .residual(c.get_bool("model.carving.residual"));
  return m;
}

}  // namespace rafare

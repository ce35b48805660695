#pragma once
// The seam between model.* keys and the networks' options structs, so
// rafare/nn and rafare/models never see a Config.
#include <string>

#include "rafare/models/hierarchical_sdf.h"
#include "rafare/models/normal_carving.h"
#include "rafare/models/sdf_nets.h"
#include "rafare/nn/pix2pixhd.h"

namespace rafare {

class Config;

struct ModelConfig {
  std::string type = "sdf";  // "sdf" (hierarchical SDF) | "occupancy" (PIFu baseline)
  models::BaseSdfNetOptions base;
  models::FineSdfNetOptions fine;
  models::OccupancyNetOptions occupancy;
  models::HierarchicalSdfOptions hierarchy;
  nn::LocalEnhancerOptions normal_net;
  nn::MultiscaleDiscriminatorOptions discriminator;
  int64_t normal_resolution = 512;  // the normal nets' image size
  double lambda_feat = 10, lambda_l1 = 10, lambda_vgg = 0;
  bool normals_gan = true;  // model.normals.gan: discriminators, LSGAN + feature matching (pix2pixHD)
  std::string vgg_weights;
  models::NormalCarvingOptions carving;
};

// Throws rafare::Error naming the key when the sizes do not fit together
// (e.g. norm groups that do not divide the channels).
ModelConfig model_config_from(const Config& config);

}  // namespace rafare

#include "rafare/data/pair_dataset_config.h"

namespace rafare {

PairDatasetOptions pair_dataset_options_from_config(const Config& c, const std::string& split) {
  const bool train = split == c.get_string("data.train_split");
  return PairDatasetOptions(c.get_string("data.root"), split)
      .resolution(c.get_int("data.resolution"))
      .points_per_item(c.get_int("data.points_per_item"))
      .skip_bad_samples(c.get_bool("data.skip_bad_samples"))
      .cache_mb(c.get_int("data.cache_mb"))
      .mesh_cache_mb(c.get_int("data.mesh_cache_mb"))
      .seed(static_cast<uint64_t>(c.get_int("runtime.seed")))
      .augment(AugmentOptions()
                   .enabled(train && c.get_bool("data.augment.enabled"))
                   .pad(c.get_float("data.augment.pad"))
                   .flip_prob(c.get_float("data.augment.flip_prob"))
                   .scale_min(c.get_float("data.augment.scale_min"))
                   .scale_max(c.get_float("data.augment.scale_max"))
                   .translate(c.get_bool("data.augment.translate"))
                   .brightness(c.get_float("data.augment.brightness"))
                   .contrast(c.get_float("data.augment.contrast"))
                   .saturation(c.get_float("data.augment.saturation"))
                   .hue(c.get_float("data.augment.hue")));
}

}  // namespace rafare

#include "rafare/core/rafare_schema.h"

#include "rafare/core/config.h"
#include "rafare/core/error.h"

namespace rafare {

void declare_runtime_keys(Schema& s) {
  s.add_int("runtime.threads", 0, "CPU threads (OpenMP and torch intra-op); 0 = all cores", Range::at_least(0))
      .add_int("runtime.seed", 0, "seed of every random generator (torch, augmentation, sampling)", Range::at_least(0))
      .add_string_matching("runtime.device", "cpu", "device to train/run on: cpu, cuda (device 0) or cuda:N",
                           "cpu|cuda(:[0-9]+)?", "cpu, cuda or cuda:N (N a device index)")
      .add_bool("runtime.deterministic", false,
                "use deterministic kernels only (reproducible, slower)");
}

void declare_data_keys(Schema& s) {
  s.add_string("data.root", "datasets/embedded", "dataset root directory (relative to the working directory)")
      .add_string("data.train_split", "train", "split used for training (a split file/folder under data.root)")
      .add_string("data.val_split", "val", "split used for validation")
      .add_int("data.resolution", 512, "input image size in pixels (square) the loader resizes/validates to",
               Range::at_least(16))
      .add_int("data.points_per_item", 5000, "3D query points sampled per training item", Range::at_least(1))
      .add_int("data.num_workers", 2, "data loader worker threads; 0 = load on the training thread",
               Range::at_least(0))
      .add_bool("data.skip_bad_samples", false,
                "skip (and log) unreadable or invalid samples instead of failing")
      .add_bool("data.augment.enabled", true, "apply training-time augmentation (never on validation)")
      .add_float("data.augment.pad", 0.1, "crop padding around the face, as a fraction of its box size",
                 Range::between(0, 1))
      .add_float("data.augment.flip_prob", 0.5, "probability of a horizontal flip (with mirrored geometry)",
                 Range::between(0, 1))
      .add_float("data.augment.scale_min", 0.9, "smallest random scale factor", Range::greater_than(0))
      .add_float("data.augment.scale_max", 1.1, "largest random scale factor", Range::greater_than(0))
      .add_bool("data.augment.translate", true, "random translation within the padding")
      .add_check("data.augment.scale_min <= data.augment.scale_max", [](const Config& c) {
        const double lo = c.get_float("data.augment.scale_min"), hi = c.get_float("data.augment.scale_max");
        if (lo > hi)
          throw Error("data.augment.scale_min = " + value_to_string(lo) + " is greater than data.augment.scale_max = " +
                      value_to_string(hi));
      });
}

const Schema& rafare_schema() {
  static const Schema schema = [] {
    Schema s;
    declare_runtime_keys(s);
    declare_data_keys(s);
    return s;
  }();
  return schema;
}

}  // namespace rafare

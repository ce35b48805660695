# The embedded dataset (datasets/embedded) with the loader and augmentation
# settings spelled out. Every value equals its schema default; a config that
# trains on this data starts with
#   _base_: data/embedded.yaml        (path relative to that config file)
# and overrides only what differs. `rafare config --schema` documents each key.
data:
  # dataset root directory (relative to the working directory)
  root: "datasets/embedded"
  # splits under data.root used for training and validation
  train_split: "train"
  val_split: "val"
  # input image size in pixels (square) the loader resizes/validates to; >= 16
  resolution: 512
  # 3D query points sampled per training item; >= 1
  points_per_item: 5000
  # data loader worker threads; 0 = load on the training thread
  num_workers: 2
  # keep decoded training samples in memory up to this many MiB; 0 = off
  cache_mb: 0
  # with uniform or surface points (train.*.uniform_fraction, surface_fraction):
  # keep the training samples' meshes and exact-distance structures up to this
  # many MiB (about 10 MiB a sample); -1 = keep all, 0 = none (rebuilt per use)
  mesh_cache_mb: -1
  # skip (and log) unreadable or invalid samples instead of failing
  skip_bad_samples: false
  # training-time augmentation (never applied to validation)
  augment:
    enabled: true
    # crop padding around the face, as a fraction of its box size; [0, 1]
    pad: 0.1
    # probability of a horizontal flip; [0, 1]
    flip_prob: 0.5
    # random scale factor range; both > 0, scale_min <= scale_max
    scale_min: 0.9
    scale_max: 1.1
    # random translation within the padding
    translate: true
    # colour jitter of the image (torchvision's ColorJitter ranges): the
    # brightness, contrast and saturation factors ~ U(max(0, 1 - v), 1 + v),
    # v in [0, 1], the hue turned by U(-v, v) of a full turn, v in [0, 0.5];
    # 0 = off
    brightness: 0.0
    contrast: 0.0
    saturation: 0.0
    hue: 0.0

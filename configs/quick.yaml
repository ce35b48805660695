# base.yaml shrunk to train all three stages on the embedded dataset
# (./tools/demo.sh makes datasets/embedded) on 2 CPU cores in about 10
# minutes: the 512 px images read at 256 px (the loader resizes), one narrow
# hourglass stack, narrow encoders and heads, fewer points and iterations.
# For the demo, CI and the embedded ablation, not for paper-scale results.
_base_: base.yaml

data:
  resolution: 256

model:
  base:
    num_stacks: 1
    stem_channels: 16
    mid_channels: 32
    features: 32
    norm_groups: 8
    mlp: [64, 48, 32, 16]
  fine:
    stem_channels: 16
    mid_channels: 32
    features: 32
    norm_groups: 8
    mlp: [64, 48, 32, 16]
  normals:
    resolution: 256
    ngf: 8
    n_downsample_global: 3
    n_blocks_global: 3
    n_blocks_local: 1
    ndf: 16
    n_layers_d: 2

train:
  checkpoint_period: 500
  val_period: 500
  log_period: 10
  # Adam: in a few hundred iterations it gets much further than the paper's
  # RMSprop (an overfit of 4 samples: 9x lower loss in 300 iterations against 1.3x).
  base:
    optimizer: "adam"
    batch_size: 4
    points: 2000
    max_iters: 1500
    # epochs: with the demo's 128 training samples, iteration 1280
    lr_steps: [40]
  fine:
    optimizer: "adam"
    batch_size: 4
    points: 2000
    max_iters: 400
    lr_steps: [10]
  normals:
    batch_size: 1
    max_iters: 600
    niter: 3
    niter_decay: 2

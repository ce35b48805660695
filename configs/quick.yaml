# base.yaml shrunk to train all three stages on the embedded dataset
# (./tools/demo.sh makes datasets/embedded) on 2 CPU cores in minutes: the
# same 512 px inputs, one narrow hourglass stack, narrow encoders and heads,
# fewer points and iterations. For the demo and CI, not for results.
_base_: base.yaml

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
  checkpoint_period: 50
  val_period: 100
  log_period: 10
  # Adam: in a few hundred iterations it gets much further than the paper's
  # RMSprop (an overfit of 4 samples: 9x lower loss in 300 iterations against 1.3x).
  base:
    optimizer: "adam"
    batch_size: 4
    points: 2000
    max_iters: 150
    lr_steps: [20]
  fine:
    optimizer: "adam"
    batch_size: 4
    points: 2000
    max_iters: 100
    lr_steps: [20]
  normals:
    batch_size: 1
    max_iters: 60
    niter: 2
    niter_decay: 2

# The demo's model until 2026-12-24 (configs/demo.yaml is now this recipe at a
# quarter of the image on twice the images): configs/quick.yaml with a
# deeper, wider f_base trained longer on a 480-sample embedded dataset (384
# training images), the data of seed 0:
#   build/bin/rafare make-dataset --out datasets/embedded_480 --count 480 --resolution 512 \
#     --grid 256 --band 0.04 --points 50000 --seed 0
#   build/bin/train --config configs/demo_480.yaml     # into experiments/demo_480
# (tools/ablation.sh makes the same dataset.) What each difference bought is
# measured in README "The demo's numbers" and experiments/ablation/RESULTS.md.
_base_: quick.yaml

data:
  root: "datasets/embedded_480"
  # decoded samples stay in memory after the first epoch (384 x ~1.7 MiB)
  cache_mb: 1024

model:
  base:
    # a deeper hourglass (4 instead of 2): CD 2.99 -> 2.62 mm at 2000 iterations
    hg_depth: 4
    # the 256 px input halved, without the stem's second halving: the same
    # 64 x 64 feature map from a cheaper stem (3.9 against 3.2 it/s, CD 2.56)
    input_downsample: 2
    down: "none"
    stem_channels: 32
    mid_channels: 64
    features: 64
    mlp: [128, 96, 64, 32]
    # 32 numbers per image appended to every feature cell (not in the paper):
    # the hidden half at 60-90 degrees needs what the whole image says; over
    # two training seeds x three datasets that bin fell 1.7-6.1% and f_base's
    # CD 1.0-2.5% (experiments/ablation/diagnostics.md)
    global_code: 32
  normals:
    # L1 alone, no discriminators (see train.normals)
    gan: false
  carving:
    # carve with the nets' maps minus the uncarved surface's own, so that
    # detail f_base + f_fine already has is not added twice (not in the
    # paper): with these nets MNE 0.0632 -> 0.0627 rad where the paper's
    # additive carving gave 0.0648 (seed 0 test; experiments/ablation/diagnostics.md)
    residual: true

train:
  base:
    # 8 images x 1000 points a step instead of 4 x 2000, for as many
    # iterations as fit the same time (0.243 against 0.162 s a step): over two
    # training seeds x three datasets f_base's CD fell in 5 of 6 pairs and
    # MNE in all 6 (experiments/ablation/diagnostics.md)
    batch_size: 8
    points: 1000
    max_iters: 5328
    # L1 on a truncated SDF (DeepSDF): the far field only has to stay on its side
    loss: "l1"
    truncation: 0.04
    # points only where the reconstruction looks (the face columns), plus a
    # tenth uniform in the cube with their SDF clamped to the truncation, so
    # that coarse to fine can prove empty cells
    face_columns: true
    uniform_fraction: 0.1
    uniform_clamp: 0.04
    # epochs of 48 iterations: iterations 3840 and 4848, the same fractions
    # of the run as before
    lr_steps: [80, 101]
  fine:
    # L1, 1000 iterations: MNE 0.068 -> 0.063 over f_base on another seed's faces
    max_iters: 1000
    loss: "l1"
  normals:
    # L1 alone (no discriminators) for 7 epochs with pix2pixHD's linear decay
    # over the last 4 (quick.yaml's niter: 3 epochs first): 11.2 degrees on
    # the val split, against 20.0 with the GAN at quick.yaml's 600 iterations
    max_iters: 0
    epochs: 7
    niter_decay: 4

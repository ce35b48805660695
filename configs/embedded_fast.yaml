# The demo of 2026-12-24 (configs/demo_720.yaml: f_base reading a quarter of
# the image, 16 images a step) on embedded_full's data (seed 7, 960 samples), its base
# trained 6250 iterations instead of 5328 (about 22 min on 2 cores). It is the
# config the demo's recipe was measured with first: CD 7-12% below
# demo_480's f_base on each of seven datasets, and with the full model 0.688x
# and 0.677x the mean shape's CD pooled over two training seeds
# (experiments/ablation/diagnostics.md, "A quarter of the image, twice the
# images"). Seed 7's faces are none of the demo's (seed 0) or the evaluation
# datasets' (seeds 1-6):
#   build/bin/rafare make-dataset --out datasets/embedded_full --count 960 --resolution 512 \
#     --grid 256 --band 0.04 --points 50000 --seed 7
#   build/bin/train --config configs/embedded_fast.yaml     # into experiments/embedded_fast
_base_: demo_720.yaml

data:
  root: "datasets/embedded_full"
  # 768 decoded training samples (~1.7 MiB each) stay in memory
  cache_mb: 2048

train:
  base:
    max_iters: 6250
    # epochs of 48 iterations: iterations 4512 and 5664 (72% and 91% of the
    # run, as the demo's)
    lr_steps: [94, 118]
  fine:
    # epochs of 192 iterations (4 images a step): iteration 960 of 1000, demo_480's
    lr_steps: [5]
  normals:
    # 4 epochs of 768 images (3072 iterations), the last at half the LR
    # (pix2pixHD's linear decay with niter 2 + niter_decay 2), as measured.
    # All three keys are pinned: the demo's own schedule has changed since,
    # and an inherited niter_decay (3 since 2026-12-24) would be another run.
    epochs: 4
    niter: 2
    niter_decay: 2

# The demo's model (./tools/demo.sh): the previous demo (configs/demo_720.yaml:
# demo_480's deeper, wider, coded f_base at a quarter of the image, 16 images
# a step, and the residual carving) on 1.5 times its training images. The
# data are the embedded dataset of seed 0 at 960 samples with val and test
# each the last 5% (`make-dataset --holdout 0.05`: 864 / 48 / 48 instead of
# 576 / 72 / 72). The time comes from the SDF stages' bfloat16 autocast
# (`precision: auto`: on a CPU with AVX512-BF16, as this project's machines;
# float32 elsewhere, where the demo takes longer) and from each stage's loader
# filling only what its step reads: the base's loop about 1.3x faster, so
# that f_base takes 6000 iterations of 864 images where demo_720 took 5328 of
# 576. Run as the demo (session 41): 0.696x the mean shape's CD pooled over
# seeds 1-6 against demo_720's 0.730x, CD and MNE lower on all six (in
# float32, session 39: 0.705x; experiments/ablation/diagnostics.md, "864
# training images, 6000 iterations" and "The demo on 864 images").
_base_: demo_720.yaml

data:
  root: "datasets/embedded"
  # 864 decoded training samples (about 1.3 MiB each for the SDF stages) stay
  # in memory
  cache_mb: 2048

train:
  base:
    precision: auto
    # epochs of 54 iterations: LR steps at iterations 4320 and 5454 (72% and
    # 91% of the run, as demo_720's and demo_480's). 5400 (session 43) saves
    # about 2 min but raises CD on all seven datasets, 0.2-3.0% (0.708x pooled
    # against 0.696x)
    max_iters: 6000
    lr_steps: [80, 101]
  fine:
    precision: auto
    # epochs of 216 iterations (4 images a step): iteration 864 of 1000, as demo_720's
    lr_steps: [4]
  normals:
    # 4 epochs of 864 images (3456 iterations), the last at half the LR
    # (pix2pixHD's niter 2 + niter_decay 2): 10.3-11.0 degrees on seven
    # datasets in session 39's run (demo_720: 7 epochs of 576, 4032
    # iterations, 9.2-9.7)
    epochs: 4
    niter: 2
    niter_decay: 2

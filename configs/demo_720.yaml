# The demo's model until 2026-12-24 (configs/demo.yaml is now this recipe on
# 960 samples, 864 for training, under bfloat16 autocast): the previous demo
# recipe (configs/demo_480.yaml: quick.yaml with a deeper, wider, coded
# f_base and the residual carving) on 1.5 times the training images, in the
# same training time. The data are the embedded dataset of seed 0 at 720
# samples (576 / 72 / 72) instead of 480:
#   build/bin/rafare make-dataset --out datasets/embedded_720 --count 720 --resolution 512 \
#     --grid 256 --band 0.04 --points 50000 --seed 0
#   build/bin/train --config configs/demo_720.yaml     # into experiments/demo_720
# f_base reads the image at a quarter of the input
# (64 px, a 32 x 32 feature map instead of 64 x 64), which halves its step
# (0.111 against 0.231 s for 8 images), so that 16 images a step (0.2 s) fit
# where the previous demo took 8, for the same 5328 iterations. On 384
# images the quarter image lost nothing (CD -0.7% pooled over seven
# datasets); 960 samples (768 training images) measured CD 1.7-7.5% below
# demo_480 on six datasets but took demo.sh to 46.5 min, past its 45
# (experiments/ablation/diagnostics.md, "A quarter of the image, twice the
# images"; configs/embedded_fast.yaml is the same recipe on seed 7's 960
# samples, trained 6250 iterations).
_base_: demo_480.yaml

data:
  root: "datasets/embedded_720"
  # 576 decoded training samples (~1.7 MiB each) stay in memory
  cache_mb: 1536

model:
  base:
    # the 256 px input area-averaged by 4 (demo_480: 2)
    input_downsample: 4

train:
  base:
    # 16 images x 1000 points a step for demo_480's 5328 iterations; epochs
    # of 36 iterations: LR steps at iterations 3852 and 4860 (72% and 91% of
    # the run, as demo_480's)
    batch_size: 16
    lr_steps: [107, 135]
  fine:
    # epochs of 144 iterations (4 images a step): iteration 864 of 1000
    # (demo_480's 960 is no epoch's end here)
    lr_steps: [6]
  normals:
    # 7 epochs of 576 images (4032 iterations), the LR constant for 4 and
    # decaying linearly over the last 3 (pix2pixHD's schedule, which is 0
    # from epoch niter + niter_decay on). The front net on the test split,
    # training seeds 0, 1, 2: 9.4, 9.6, 10.8 degrees; with 5 epochs (niter
    # 3 + 2) 10.9, 11.4, 13.0, past issue 11's 12 for the third. The two
    # epochs cost 2.2 min (experiments/ablation/diagnostics.md, "The normal
    # nets' 7 epochs").
    epochs: 7
    niter: 4
    niter_decay: 3

# The demo's training time on embedded_full's 768 training images: demo.yaml
# with f_base reading the image at a quarter of the input (64 px, a 32 x 32
# feature map instead of 64 x 64), which halves the step (0.111 against
# 0.231 s for 8 images), so that 16 images a step (0.197 s) fit where the
# demo takes 8. Its base trains 6250 iterations in about 22 min on 2 cores
# (the demo's 21.6), and measures CD 7-12% below the demo's f_base on each
# of seven datasets
# (experiments/ablation/diagnostics.md, "A quarter of the image, twice the
# images"). The data are embedded_full's (seed 7, 960 samples):
#   build/bin/rafare make-dataset --out datasets/embedded_full --count 960 --resolution 512 \
#     --grid 256 --band 0.04 --points 50000 --seed 7
#   build/bin/train --config configs/embedded_fast.yaml     # into experiments/embedded_fast
_base_: demo.yaml

data:
  root: "datasets/embedded_full"
  # 768 decoded training samples (~1.7 MiB each) stay in memory
  cache_mb: 2048

model:
  base:
    # the 256 px input area-averaged by 4 (the demo: 2)
    input_downsample: 4

train:
  base:
    batch_size: 16
    max_iters: 6250
    # epochs of 48 iterations: iterations 4512 and 5664 (72% and 91% of the
    # run, as the demo's)
    lr_steps: [94, 118]
  fine:
    # epochs of 192 iterations (4 images a step): iteration 960 of 1000, the demo's
    lr_steps: [5]
  normals:
    # 4 epochs of 768 images (3072 iterations; the demo's 7 of 384 are 2688),
    # the LR halved for the last (pix2pixHD's linear decay: quick.yaml's
    # niter 3 would leave none of it within 4 epochs)
    epochs: 4
    niter: 2
    niter_decay: 2

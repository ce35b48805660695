# The demo's model (./tools/demo.sh): the previous demo recipe
# (configs/demo_480.yaml: quick.yaml with a deeper, wider, coded f_base and the
# residual carving) on twice the training images, in the same training time.
# The data are the embedded dataset of seed 0 at 960 samples (768 / 96 / 96)
# instead of 480; f_base reads the image at a quarter of the input (64 px, a
# 32 x 32 feature map instead of 64 x 64), which halves its step (0.111
# against 0.231 s for 8 images), so that 16 images a step (0.197 s) fit where
# the previous demo took 8: the same 5328 iterations, the same epochs of 48
# iterations, twice the images seen. On 384 images the quarter image lost
# nothing (CD -0.7% pooled over seven datasets); on 768 the base measured
# CD 7-12% lower than the previous demo's on each
# (experiments/ablation/diagnostics.md, "A quarter of the image, twice the
# images"; configs/embedded_fast.yaml is the same on seed 7's data, trained
# 6250 iterations).
_base_: demo_480.yaml

data:
  root: "datasets/embedded"
  # 768 decoded training samples (~1.7 MiB each) stay in memory
  cache_mb: 2048

model:
  base:
    # the 256 px input area-averaged by 4 (demo_480: 2)
    input_downsample: 4

train:
  base:
    # 16 images x 1000 points a step, 5328 iterations, LR steps at epochs 80
    # and 101 (iterations 3840 and 4848, 72% and 91%): demo_480's
    batch_size: 16
  fine:
    # epochs of 192 iterations (4 images a step): iteration 960 of 1000, demo_480's
    lr_steps: [5]
  normals:
    # 4 epochs of 768 images (3072 iterations; demo_480's 7 of 384 are 2688),
    # the LR halved for the last (pix2pixHD's linear decay: quick.yaml's
    # niter 3 would leave none of it within 4 epochs)
    epochs: 4
    niter: 2
    niter_decay: 2

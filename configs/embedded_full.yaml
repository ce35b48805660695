# The embedded model at full length, past the demo's 45 minutes: demo_long.yaml
# (f_base trained twice as long as the demo's) on twice the training images, a
# 960-sample embedded dataset (768 / 96 / 96) instead of the demo's 480. With
# the demo's 384 images three times the base's training overfits; on 768,
# twice the training is at most 0.75x the mean shape's CD on every dataset
# tried (experiments/ablation/diagnostics.md, "The embedded model at full length").
# The dataset is made with seed 7 so that it shares no face with the
# evaluation datasets (the demo's seed 0, seeds 1-6):
#   build/bin/rafare make-dataset --out datasets/embedded_full --count 960 --resolution 512 \
#     --grid 256 --band 0.04 --points 50000 --seed 7
#   build/bin/train --config configs/embedded_full.yaml     # into experiments/embedded_full
# Everything else is demo_long's: the same iterations and LR steps of every
# stage but the normal nets, which train their 7 epochs on twice the images.
_base_: demo_long.yaml

data:
  root: "datasets/embedded_full"
  # 768 decoded training samples (~1.7 MiB each) stay in memory
  cache_mb: 2048

train:
  base:
    # epochs of 96 iterations: iterations 7680 and 9696, demo_long's
    lr_steps: [80, 101]
  fine:
    # epochs of 192 iterations (4 images a step): iteration 960 of 1000, the demo's
    lr_steps: [5]

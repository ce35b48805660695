# The previous demo's model (configs/demo_480.yaml) with f_base trained twice as long:
# 10656 iterations of 8 images x 1000 points instead of 5328 (about 45 min of
# the base on 2 cores instead of 22), the LR steps at the same fractions of
# the run. Everything else, f_fine and the normal nets included, is the
# demo's. What it buys over the demo is measured in
# experiments/ablation/diagnostics.md ("Twice the base's training").
_base_: demo_480.yaml

train:
  base:
    max_iters: 10656
    # epochs of 48 iterations: iterations 7680 and 9696 (72% and 91%, as the demo's)
    lr_steps: [160, 202]

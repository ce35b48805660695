# The demo's model (./tools/demo.sh): configs/quick.yaml with a wider f_base
# trained longer, with two LR drops. On the embedded data (128 training
# samples read at 256 px) this took the test CD of f_base from 4.23 mm
# (quick.yaml) to 2.66 mm at 3000 iterations; see README "The demo's numbers".
_base_: quick.yaml

model:
  base:
    stem_channels: 32
    mid_channels: 64
    features: 64
    mlp: [128, 96, 64, 32]

train:
  base:
    max_iters: 5000
    # epochs (32 iterations each with 128 samples): iterations 2880 and 4480
    lr_steps: [90, 140]

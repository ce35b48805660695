# The paper's settings (FACTS.md 1): 512 input, f_base with 4 stacks, 5000
# points per image, RMSprop 1e-3 with a one-epoch warm-up from 1e-4, x0.1 at
# epoch 10, 30 epochs (batch 12 base, 24 fine); f_norm pix2pixHD LocalEnhancers
# with Adam 2e-4, constant then linear decay. Every value not set here is the
# schema default (`rafare config --print configs/base.yaml` shows them all).
_base_: data/embedded.yaml

model:
  type: "sdf"
  fine_target: "paper"
  base:
    num_stacks: 4
    hg_depth: 2
  carving:
    kernel: "sobel"

train:
  base:
    batch_size: 12
    epochs: 30
    lr: 0.001
  fine:
    batch_size: 24
    epochs: 30
  normals:
    batch_size: 1

# configs/demo_uniform.yaml with the uniform points' SDF clamped to +-0.15
# cube units (DeepSDF's truncation): far targets no longer dominate the
# squared loss, and a clamped distance still proves a coarse cell empty when
# it exceeds the cell's diagonal (0.124 at 256^3 from 32^3 cells).
_base_: demo_uniform.yaml

train:
  base:
    uniform_clamp: 0.15

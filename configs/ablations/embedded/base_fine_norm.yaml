# Table 4, row "f_base + f_fine + f_norm" (the full method), at the embedded
# scale: configs/quick.yaml itself.
_base_: ../../quick.yaml

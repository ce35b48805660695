# Table 4, row "f_base + f_fine + f_norm": the full method, which is configs/base.yaml itself.
_base_: ../base.yaml

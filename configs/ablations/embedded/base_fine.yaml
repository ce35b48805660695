# Table 4, row "f_base + f_fine", at the embedded scale of configs/quick.yaml.
_base_: ../../quick.yaml
train:
  normals: {enabled: false}

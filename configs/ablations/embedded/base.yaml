# Table 4, row "f_base", at the embedded scale of configs/quick.yaml.
_base_: ../../quick.yaml
train:
  fine: {enabled: false}
  normals: {enabled: false}

# Table 4, row "f_base": the stacked-hourglass SDF alone.
_base_: ../base.yaml
train:
  fine: {enabled: false}
  normals: {enabled: false}

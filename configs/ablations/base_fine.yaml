# Table 4, row "f_base + f_fine": no normal carving.
_base_: ../base.yaml
train:
  normals: {enabled: false}

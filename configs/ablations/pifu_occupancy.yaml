# Table 4, row "PIFu": PIFu's occupancy net (sigmoid head, inside/outside labels, MSE) in place of f_base; no f_fine, no f_norm.
_base_: ../base.yaml
model:
  type: "occupancy"
train:
  fine: {enabled: false}
  normals: {enabled: false}

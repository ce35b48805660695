# Table 4, row "PIFu", at the embedded scale of configs/quick.yaml: PIFu's
# occupancy net (sigmoid head, inside/outside labels, MSE) in place of f_base;
# no f_fine, no f_norm. The paper-scale row is ../pifu_occupancy.yaml.
_base_: ../../quick.yaml
model:
  type: "occupancy"
train:
  fine: {enabled: false}
  normals: {enabled: false}

# Table 4, row "PIFu": PIFu's occupancy net (sigmoid head, inside/outside labels, MSE) in place of f_base; no f_fine, no f_norm.
_base_: ../base.yaml
model:
  type: "occupancy"
train:
  # PIFu's sampling (FACTS.md 3): 4N points on the surface moved by N(0, sigma^2)
  # and N/4 uniform in the cube (16:1), labelled by the mesh's inside test, so
  # that the row compares the methods and not their samples. sigma 0.04 cube
  # units (5 mm): PIFu's 5 cm on a 180 cm body is 2.8% of its size, 5.6 mm of
  # a 200 mm head; 0.04 is also the SDF rows' band.
  base:
    surface_fraction: 0.9411764705882353  # 16/17
    uniform_fraction: 0.058823529411764705  # 1/17
    surface_sigma: 0.04
    uniform_clamp: 0.04  # occupancy needs only the side: the far points' distance is not searched for
  fine: {enabled: false}
  normals: {enabled: false}

# configs/demo.yaml with 1/16 of f_base's training points drawn uniformly in
# the cube, their exact SDF taken from each sample's mesh.obj (PIFu's uniform
# points; DeepSDF's 6%). The band samples alone leave the SDF far from the
# face untaught (near 0 there), so coarse-to-fine reconstruction refines
# nearly every face column; see README "The demo's numbers".
_base_: demo.yaml

train:
  base:
    uniform_fraction: 0.0625

# One Table 2 arm carrying the bar along the paper path: a cooperative scene with n = 1,
# which must reproduce the single-arm evaluation exactly.
name: one_3r_bar
object: ../objects/bar.yaml
task: ../tasks/paper_line.yaml
weights: default
load_sharing: equal
arms:
  - name: arm
    robot: ../robots/planar_3r.urdf
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

# Two Table 2 arms carrying the bar (Table 3) along the paper path (docs/method.md#the-task).
# Arm "left" stands at the origin as in the paper; arm "right" stands 1.5 m further along x,
# so that the pair straddles the path. Each carries half the bar (equal load sharing, the
# paper's assumption).
name: two_3r_bar
object: ../objects/bar.yaml
task: ../tasks/paper_line.yaml
weights: default
load_sharing: equal          # or min-norm: the bar's wrench distributed by the pseudo-inverse of G
candidates: {pitch: 0.1}     # the default grid: 105 candidates
arms:
  - name: left
    robot: ../robots/planar_3r.urdf
    base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}     # [m], [rad]
  - name: right
    robot: ../robots/planar_3r.urdf
    base: {xyz: [1.5, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

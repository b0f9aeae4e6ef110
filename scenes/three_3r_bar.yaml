# Three Table 2 arms carrying the bar along the paper path (n > 2). A coarser grid (pitch
# 0.25 m: 27 candidates) keeps the ordered tuples at a few hundred thousand.
name: three_3r_bar
object: ../objects/bar.yaml
task: ../tasks/paper_line.yaml
weights: default
load_sharing: equal
candidates: {pitch: 0.25}
min_distance: 0.3            # [m] between any two grasp points
arms:
  - name: left
    robot: ../robots/planar_3r.urdf
    base: {xyz: [-0.5, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  - name: middle
    robot: ../robots/planar_3r.urdf
    base: {xyz: [0.75, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  - name: right
    robot: ../robots/planar_3r.urdf
    base: {xyz: [2.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}

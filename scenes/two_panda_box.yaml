# Two Franka Panda arms carrying a long box along a spatial line between them. The arms face
# each other across the path (bases 0.9 m apart along y, turned +-90 deg about z).
name: two_panda_box
object: ../objects/long_box.yaml
task: ../tasks/spatial_line.yaml
weights: default
load_sharing: equal
candidates: {pitch: 0.1}
min_distance: 0.2
max_tuples: 2000
arms:
  - name: panda_left
    robot: panda
    base: {xyz: [0.5, -0.45, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]}
  - name: panda_right
    robot: panda
    base: {xyz: [0.5, 0.45, 0.0], rpy: [0.0, 0.0, -1.5707963267948966]}

# Which variant of the paper's 3R arm, placed where, for which object? 2 x 3 x 2 x 2 = 24 jobs.
# Paths are relative to this file, the working directory or mag's bundled data; bare names are
# bundled objects/*.yaml and tasks/*.yaml. See docs/cli.md, section "Sweeps".
name: paper_arms
robots:
  - planar_3r                         # the paper's arm (Table 2) with its sidecar
  - robot: planar_3r
    name: 3r_low_gear                 # the same arm with a quarter of the reflected rotor inertia
    armature: [0.5, 0.5, 0.5]         # [kg m^2] (sidecar fields override the sidecar)
objects: [l_shape, rectangle, bar]
tasks: [paper_line]
weights: [default, dynamic]
bases:                                # base pose in the world: xyz [m], rpy [rad]
  - {name: origin, xyz: [0, 0, 0]}
  - {name: shifted, xyz: [0.25, 0, 0]}
lc: [1.0]                             # [m]
combinations: product                 # or a list of {robot, object, task, weights, base, lc} names

# A small box for spatial tasks: 0.20 x 0.06 x 0.08 m, 2 kg, uniform (inertia computed from size).
name: box
shape: box
size: [0.20, 0.06, 0.08]   # [m] edges along the object's x, y, z: 0.06 fits a 0.08 m gripper with margin
mass: 2.0                  # [kg]; inertia omitted: computed for a uniform box about its COM
source: "mag example object (not from the paper)"

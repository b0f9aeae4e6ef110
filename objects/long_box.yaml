# A long box for two-arm grasps: 0.60 x 0.20 x 0.06 m (0.06 fits a 0.08 m gripper with margin), 6 kg, uniform (inertia computed).
name: long_box
shape: box
size: [0.60, 0.20, 0.06]
mass: 6.0
source: "mag example object (not from the paper)"

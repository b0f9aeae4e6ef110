# Sidecar of planar_3r_limited.urdf (a copy of planar_3r.yaml): what URDF cannot carry (docs/method.md#case-study-data).
ee_frame: ee            # tool frame: tip of link 3
# Reflected rotor inertia per joint [kg m^2]: rotor 2e-4 kg m^2 x gear ratio 100^2 = 2.0
armature: [2.0, 2.0, 2.0]
task_space: planar      # rows (vx, vy, wz) of the world-aligned EE Jacobian
ik: analytic_3r         # closed-form IK, both elbow branches (docs/method.md#analytic-3r-ik)

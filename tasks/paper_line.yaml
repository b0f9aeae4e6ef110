# The paper's manipulation task (section 3.1), as fixed by docs/method.md#the-task:
# the object COM moves from (0, 1) to (1.5, 1) m with a quintic time scaling,
# orientation fixed at 10 deg about +z, in a vertical plane (y up).
name: paper_line
space: planar              # planar: positions in the x-y plane, rotations about +z only
start:
  position: [0.0, 1.0, 0.0]  # [m], world
  rpy_deg: [0.0, 0.0, 10.0]  # roll-pitch-yaw of the object frame [deg]
end:
  position: [1.5, 1.0, 0.0]
  rpy_deg: [0.0, 0.0, 10.0]
duration: 2.0                # T [s]; the paper's coefficients are in its ref. [53], not available
samples: 101                 # K, uniform on [0, T], both ends included
gravity: [0.0, -9.81, 0.0]   # [m/s^2], world

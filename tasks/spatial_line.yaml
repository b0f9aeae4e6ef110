# A spatial move in front of a table-top arm: the box COM goes 0.3 m along y and 0.1 m up
# while turning 30 deg about z. Poses in the world (the arm's base at the origin, z up).
name: spatial_line
space: spatial
start:
  position: [0.5, -0.15, 0.35]  # [m]
  rpy_deg: [0.0, 0.0, 0.0]      # [deg]
end:
  position: [0.5, 0.15, 0.45]
  rpy_deg: [0.0, 0.0, 30.0]
duration: 2.0                   # [s]
samples: 51
gravity: [0.0, 0.0, -9.81]      # [m/s^2]

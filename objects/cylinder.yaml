# A cylinder (axis along the object's z), steel, mass and inertia computed from density.
name: cylinder
shape: cylinder
radius: 0.04     # [m]
length: 0.20     # [m]
density: 2700.0  # [kg/m^3] aluminium; mass = density x volume = 2.71 kg
source: "mag example object (not from the paper)"

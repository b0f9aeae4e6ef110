# Rectangle of Cheraghpour, Moosavian and Nahvi (2011), Table 3; docs/method.md#case-study-data.
name: rectangle
shape: polygon
# Outline in a drawing frame [m]; the object frame is these axes translated to the centroid.
outline: [[-0.625, -0.25], [0.625, -0.25], [0.625, 0.25], [-0.625, 0.25]]
mass: 22.27                                        # [kg], Table 3 as printed
inertia: {ixx: 0.5651, iyy: 2.9035, izz: 3.4611}   # [kg m^2] about the COM, object axes; Table 3 as printed
source: "Cheraghpour et al. 2011, Table 3"
note: >-
  Mass and inertia are the table's values, kept as printed: they do not follow from
  the 1.25 x 0.5 m outline with density 7200 kg/m^3 and thickness 0.045 m.

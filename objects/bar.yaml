# Bar of Cheraghpour, Moosavian and Nahvi (2011), Table 3; docs/method.md#case-study-data.
name: bar
shape: polygon
# Outline in a drawing frame [m]; the object frame is these axes translated to the centroid.
outline: [[-1.0, -0.2], [1.0, -0.2], [1.0, 0.2], [-1.0, 0.2]]
mass: 19.44                                        # [kg], Table 3 as printed
inertia: {ixx: 0.1491, iyy: 6.4833, izz: 6.6258}   # [kg m^2] about the COM, object axes; Table 3 as printed
source: "Cheraghpour et al. 2011, Table 3"
note: >-
  Mass and inertia are the table's values, kept as printed: they do not follow from
  the 2.0 x 0.4 m outline with density 7200 kg/m^3 and thickness 0.045 m.

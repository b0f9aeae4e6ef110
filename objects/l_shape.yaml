# L-shape of Cheraghpour, Moosavian and Nahvi (2011), Table 3; docs/method.md#case-study-data.
name: l_shape
shape: polygon
# Outline in a drawing frame [m]. The paper gives only the 1.5 x 0.9 m envelope; the
# leg width 0.3 m is our choice. The object frame is these axes translated to
# the centroid of the outline, (0.578571..., 0.278571...) in this frame.
outline: [[0.0, 0.0], [1.5, 0.0], [1.5, 0.3], [0.3, 0.3], [0.3, 0.9], [0.0, 0.9]]
mass: 23.7                                       # [kg], Table 3 as printed
inertia: {ixx: 1.135, iyy: 4.701, izz: 5.793}    # [kg m^2] about the COM, object axes; Table 3 as printed
source: "Cheraghpour et al. 2011, Table 3"
note: >-
  Mass and inertia are the table's values, kept as printed: they do not follow from
  the outline with density 7200 kg/m^3 and thickness 0.045 m.

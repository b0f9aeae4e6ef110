# mag's settings for example-robot-data's Franka Emika Panda (its URDF has no sidecar beside it).
# The Franka hand, in the tool frame panda_hand_tcp (same axes as panda_hand, 0.1034 m below it):
# the fingers close along y; each finger joint moves 0 .. 0.04 m, so the opening is 0 .. 0.08 m.
# The finger pads span 0.0945 .. 0.1129 m below panda_hand (collision boxes of example-robot-data),
# the palm ends at 0.066 m: a tool point 0.02 m inside the surface puts the pads on the object and
# keeps the palm 0.017 m off it.
ee_frame: panda_hand_tcp
gripper:
  opening: [0.0, 0.08]            # [m] Franka hand: 80 mm stroke
  closing_axis: [0.0, 1.0, 0.0]   # tool frame
  finger_depth: 0.02              # [m]
  finger_joints: [panda_finger_joint1, panda_finger_joint2]
  touch_links: [panda_leftfinger, panda_rightfinger]
  margin: 0.01                    # [m] opening beyond the chord while holding

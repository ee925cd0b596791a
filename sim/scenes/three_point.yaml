# Fig. 10b and Fig. 17: three-point grasp, the distal phalanx turned in to touch as well.
# The paper's baseball (73 mm) is too small for this palm: between joints A 60 mm apart a
# cylinder needs a radius above 36.5 mm to reach both phalanges, the distal contact then falls
# below the centre, and the distal drive stops at theta3 = +15 deg. This 125 mm ball, held fixed,
# is checked with sim.model.statics (tests/sim/test_scenes.py): centre (-30, 70) mm in the right
# finger's frame, theta1 = -2.4 deg, theta4 = 49.0 deg, theta3 = 6.7 deg (inside the end stops)
# for the distal contact 19.5 mm along KI; for tau_a1 = 800 Nmm and tau_a3 = 50 Nmm,
# f = 8.7, 4.0, 2.6 N, all pushing. The fingertips stay 46 mm apart: the distal phalanges do
# not cross. That statics has links of no thickness: with the plant's 6 mm phalanges and 5 mm
# pads the pad meets this ball at its end by K (2-5 mm), and the adaptive grasp ends proximal +
# distal (README, "The adaptive grasp"); a 116 mm ball gives all three contacts
# (tests/e2e/test_adaptive_distal.py).
name: three_point
description: three-point grasp of a fixed 125 mm ball using the distal phalanges (Fig. 10b, 17)
gripper:
  theta1_deg: -30.0
  theta3_deg: [-45.0, -45.0]
objects:
  - name: ball
    shape: cylinder
    radius_mm: 62.5
    x_mm: 0.0
    y_mm: 70.0
    fixed: true
    friction: 0.5

# Fig. 18-21: a thin object lying on a table, picked up by closing the fingertips along the
# surface. Palm frame at time 0 (mm), +y toward the table. Checked with sim.model.kinematics
# (tests/sim/test_scenes.py): in parallel mode the fingertip I is at y = 124.6 mm open
# (theta1 = -30 deg) and reaches y = 151 mm once theta1 passes 8 deg, so the pads meet the
# surface at 150 mm while still well apart; from there the springs twist (theta4 leaves
# the stopper) and the distal phalanges, held at theta3 = -45 deg, stay parallel (Fig. 18).
name: coin_table
description: a coin lying on a flat table (Fig. 20b)
gripper:
  theta1_deg: -30.0
  theta3_deg: [-45.0, -45.0]
table:
  surface_mm: 150.0
  inclination_deg: 0.0
  friction: 0.4
objects:
  - name: coin            # a US quarter: 24.26 mm across, 1.75 mm thick, 5.67 g
    shape: plate
    length_mm: 24.26
    thickness_mm: 1.75
    x_mm: 0.0000
    y_mm: 149.1250             # lying on the surface: its centre half a thickness above it
    angle_deg: 0.0
    fixed: false
    mass_g: 5.67
    friction: 0.8
# The arm waits for the pinch (the demo starts contact_lift as the scene starts; the pinch
# takes 4.4-5.3 s from the open gripper), then lifts: an arm program would start on the status
# phase "lifting" instead.
arm:
  - {move: stop, duration_s: 6.0}
  - {move: lift, distance_mm: 30.0, speed_mm_s: 10.0}
  - {move: stop, duration_s: 2.0}

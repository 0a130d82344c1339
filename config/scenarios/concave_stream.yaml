# Thesis §4.5, Figs. 4.27-4.28: the concave obstacle of concave.yaml with the Table 4.4 stack, in
# which the adaptive stream (Eqs. 4.21-4.24) circumvents the union of the two ellipsoids; the
# end-effector escapes and reaches the goal.
name: concave_stream
description: >
  Attract tool0 from (0.5, 0.5, -0.5) m to (-0.5, 0.5, -0.5) m with the Table 4.4 stack in
  attractor mode: safety bounds / collision avoidance / adaptive stream / goal attractor. Same
  two overlapping ellipsoids (Fig. 3.13's circles extruded along z) as concave.yaml.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 11.0
# tool0 at the thesis start (0.5, 0.5, -0.5) m (UR10Model.inverse_position from the arc start).
initial_q: [0.5539, -0.1407, 1.5553, -2.0419, -1.589, 0.0]
stack: table_4_4
mode: attractor
sim:
  mode: servo
goals:
  - {t: 0.2, position: [-0.5, 0.5, -0.5]}
obstacles:
  # Fig. 3.13's two circles extruded along z: overlapping ellipsoids 0.15 m thick and 0.8 m
  # tall, 0.12 m either side of the line (in y); the notch, where they meet, faces the start.
  - name: twin_left
    appear: 0.0
    center: [0.15, 0.38, -0.5]
    semi_axes: [0.15, 0.15, 0.4]
  - name: twin_right
    appear: 0.0
    center: [0.15, 0.62, -0.5]
    semi_axes: [0.15, 0.15, 0.4]
expect:
  contacts: 0
  goal_error: 0.01

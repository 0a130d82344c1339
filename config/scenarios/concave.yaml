# Thesis §3.2.6, Fig. 3.13: two overlapping round obstacles between start and goal form a concave
# obstacle. With collision avoidance (Eqs. 3.11-3.12) above the goal attractor the lexicographic
# order never lets the end-effector back out of the notch: the stack gets stuck, as expected.
name: concave
description: >
  Attract tool0 from (0.5, 0.5, -0.5) m to (-0.5, 0.5, -0.5) m with the stack safety bounds /
  collision avoidance / goal attractor (config/stacks/goal_attractor.yaml). Two overlapping
  "spheres" 0.24 m apart across the straight line, 0.35 m from the start: Fig. 3.13's circles,
  extruded along z into ellipsoids (semi-axes 0.15, 0.15, 0.4 m) because in 3-D the notch of two
  plain spheres is a saddle (their ring of intersection curves towards the goal and the arm
  slides around it); the vertical groove of the extruded pair is a true local minimum of the
  attractor, as the circles' notch is in the plane. The goal is at the start's height.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 5.0
# tool0 at the thesis start (0.5, 0.5, -0.5) m (UR10Model.inverse_position from the arc start).
initial_q: [0.5539, -0.1407, 1.5553, -2.0419, -1.589, 0.0]
stack: goal_attractor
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
  # The thesis expects this stack to stop at the obstacle: stuck farther than this from the goal.
  stuck: 0.5

# Beyond the thesis (§7 names moving obstacles as future work): a sphere crosses the path at
# 0.3 m/s (the obstacle-velocity term of Eq. 3.12) and the goal changes mid-motion (the DMP's
# goal travels to the new one, Eq. 5.7 with a moving goal).
name: moving_obstacle
description: >
  Track the closed-loop DMP (Eq. 5.7) of the Table 6.1 arc with the Table 4.4 stack as in
  avoid_vortex (config/stacks/table_4_4_smooth.yaml). A sphere of radius 0.15 m comes head-on:
  it starts at (-0.54, 0.915, -0.24) m and moves at 0.3 m/s along +x, through the point where
  tool0 is at t = 3 s without it (0.36, 0.915, -0.24), and vanishes at 6 s; at t = 5 s the goal
  changes from the arc's end to (-0.55, 0.75, 0.35) m.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 16.0
# tool0 at the arc start (0.53, 0.57, -0.47) m (UR10Model.inverse_position, as avoid_vortex).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: table_4_4_smooth
mode: tracking
dmp:
  demo: ellipsoid_arc
  arc_table: '6.1'
  formulation: modified
  tau: 10.0
  n_basis: 100
  coupling: none
  closed_loop: true
sim:
  mode: servo
goals:
  - {t: 0.5, position: [-0.67, 0.57, 0.4724778]}
  - {t: 5.0, position: [-0.55, 0.75, 0.35]}
obstacles:
  - name: crossing_sphere
    appear: 0.0
    center: [-0.54, 0.915, -0.24]
    radius: 0.15
    velocity: [0.3, 0.0, 0.0]
    vanish: 6.0
expect:
  contacts: 0
  goal_error: 0.01

# Thesis §6.3.1, Figs. 6.7-6.8: collision avoidance in the stack, Eq. 3.11 for tool0 and Eq. 3.12
# for the link segments, above the tracking of the DMP (Eq. 5.7). The same arc and sphere as
# avoid_in_dmp and avoid_vortex (§6.3).
name: avoid_in_stack
description: >
  Track the closed-loop DMP (Eq. 5.7) of the Table 6.1 arc with the stack safety bounds /
  collision avoidance of tool0 and the links (Eqs. 3.11-3.12) / tracking
  (config/stacks/collision_avoidance.yaml). The sphere of §6.3 (centre (0.0, 1.0, -0.1) m,
  R = 0.3 m) sits on the arc: avoidance switches on and off as the DMP, restarted from the
  deviated end-effector, runs into the sphere again (the "rebounds" of §6.3.1).
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 14.0
# tool0 at the arc start (0.53, 0.57, -0.47) m (UR10Model.inverse_position, as avoid_vortex).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: collision_avoidance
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
  # The arc end for p = 0.5: (u_x cos(pi) - u_x + x0, u_y sin(pi) + y0, c_z pi + z0).
  - {t: 0.5, position: [-0.67, 0.57, 0.4724778]}
obstacles:
  - name: sphere_6_3
    appear: 0.0
    center: [0.0, 1.0, -0.1]
    radius: 0.3
expect:
  contacts: 0
  goal_error: 0.01

# Thesis §6.1, Table 6.1, Fig. 6.5: track the DMP (Eq. 5.7) of the ellipsoid arc (Eq. 5.17) with
# no obstacle.
name: dmp_ellipsoid
description: >
  Track the closed-loop DMP (Eq. 5.7) of the Table 6.1 arc (u_x 0.6 m, u_y 0.5 m, c_z 0.3 m/rad,
  start (0.53, 0.57, -0.47) m, p = 0.5, t_f = tau = 10 s) with the plain stack safety bounds /
  tracking (config/stacks/bounds_tracking.yaml). No obstacle.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 12.0
# tool0 at the arc start (0.53, 0.57, -0.47) m (UR10Model.inverse_position, as avoid_vortex).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: bounds_tracking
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
expect:
  contacts: 0
  goal_error: 0.01

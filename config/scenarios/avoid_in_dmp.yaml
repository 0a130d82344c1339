# Thesis §6.3.2, Figs. 6.9-6.11: the obstacle is avoided by the trajectory generator, the DMP of
# Eq. 5.18 (Eq. 5.7 plus the coupling term p(x, v)) with the dynamic potential of Eq. 4.14. The
# DMP knows tool0's path only: with the thesis's plain stack (safety bounds / tracking,
# config/stacks/bounds_tracking.yaml) tool0 clears the sphere but the forearm sweeps through it
# (about -10 cm of clearance here), so the stack keeps avoidance for the link segments
# (config/stacks/link_avoidance.yaml), none for tool0. Same arc and sphere as avoid_in_stack and
# avoid_vortex.
name: avoid_in_dmp
description: >
  Track the closed-loop DMP of Eq. 5.18 (the Table 6.1 arc learned with Eq. 5.7, coupling term
  Eq. 4.14 with lambda = 3 m^2, beta = 2) with the stack safety bounds / link-segment avoidance
  (Eq. 3.12) / tracking. The sphere of §6.3 (centre (0.0, 1.0, -0.1) m, R = 0.3 m) bends the
  DMP's own path; the controller has no avoidance row for tool0.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 14.0
# tool0 at the arc start (0.53, 0.57, -0.47) m (UR10Model.inverse_position, as avoid_vortex).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: link_avoidance
mode: tracking
dmp:
  demo: ellipsoid_arc
  arc_table: '6.1'
  formulation: modified
  tau: 10.0
  n_basis: 100
  coupling: dynamic_potential
  potential_strength: 3.0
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

# Thesis §6.3.2 as printed: the DMP of Eq. 5.18 with the term of Eq. 4.14 and the plain stack
# safety bounds / tracking (config/stacks/bounds_tracking.yaml). The DMP steers tool0 around the
# sphere, but nothing keeps the links out: the forearm sweeps through it. Kept to show why
# avoid_in_dmp adds link-segment avoidance to the stack; the expected result is a contact.
name: avoid_in_dmp_plain
description: >
  avoid_in_dmp with the thesis's plain stack safety bounds / tracking: tool0 follows the DMP's
  bent path around the sphere of §6.3 (centre (0.0, 1.0, -0.1) m, R = 0.3 m), the forearm does
  not clear it.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 14.0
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
  # The plain stack cannot keep the links out: the sim must see them touch the sphere.
  contacts_expected: true
  goal_error: 0.01

# Thesis §3.2.3 (Eq. 3.9, Fig. 3.4): a workspace box above the tracking task. The DMP path (the
# Table 6.1 arc) leaves the box z <= 0; tool0 stops at the border and slides along it.
name: workspace_limit
description: >
  Track the DMP (Eq. 5.7) of the Table 6.1 arc with the stack safety bounds / workspace box
  (config/stacks/workspace_box.yaml: z <= 0 m) / tracking. The arc climbs to z = 0.47 m, so
  from its middle on tool0 rides the border z = 0 and ends under the arc's end, not at it.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 12.0
# tool0 at the arc start (0.53, 0.57, -0.47) m (UR10Model.inverse_position, as avoid_vortex).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: workspace_box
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
  # tool0 never leaves the box by more than this (m) and ends on its border z = 0.
  workspace_max: [2.0, 2.0, 0.0]
  workspace_tolerance: 0.005
  end_on_border: 0.01

# avoid_vortex (thesis §6.3.3) with the stack of Table 4.4 as printed (config/stacks/table_4_4.yaml):
# the stream's goal is the tracked DMP target, a point just ahead of tool0, so the angle at the
# obstacle between tool0 and that goal (Fig. 4.18) stays small and the stream never switches on;
# the collision avoidance level does the avoiding, as in §6.3.1. Kept to show why avoid_vortex
# uses table_4_4_smooth.
name: avoid_vortex_table_4_4
description: >
  Track the DMP (Eq. 5.7, closed on the measured end-effector) of the ellipsoid arc of Table 6.1
  (u_x 0.6 m, u_y 0.5 m, c_z 0.3 m/rad, start (0.53, 0.57, -0.47) m, p = 0.5, t_f = tau = 10 s)
  with the Table 4.4 stack: safety bounds / collision avoidance of tool0 and the links /
  adaptive stream / tracking / damping. The sphere of §6.3 (centre (0.0, 1.0, -0.1) m,
  R = 0.3 m) sits on the arc's midpoint (-0.07, 1.07, 0.0): the arm has to go around it.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47) are free space below the base. Note that the
  UR controller's own `base` frame is base_link turned by pi about z; the thesis's numbers are
  read in base_link here, where the whole arc lies within reach (0.91-1.08 m from the base).
duration: 14.0
# tool0 at the arc's start (0.53, 0.57, -0.47) m, elbow up, wrist down (inverse kinematics of
# UR10Model from a nearby guess).
initial_q: [0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0]
stack: table_4_4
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
  # The arc's end for p = 0.5: (u_x cos(pi) - u_x + x0, u_y sin(pi) + y0, c_z pi + z0).
  - {t: 0.5, position: [-0.67, 0.57, 0.4724778]}
obstacles:
  - name: sphere_6_3
    appear: 0.0
    center: [0.0, 1.0, -0.1]
    radius: 0.3
expect:
  contacts: 0
  goal_error: 0.01

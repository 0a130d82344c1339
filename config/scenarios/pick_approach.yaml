# Beyond the thesis (issue 18): a pick approach, position and "gripper down", demonstrated and
# reproduced by the position and quaternion DMPs on one phase, tracked with the pick_down stack
# while a sphere sits on the demonstrated path.
name: pick_approach
description: >
  Learn config/demos/pick_approach.csv (t, x, y, z, qx, qy, qz, qw; 6 s at 100 Hz): tool0 moves
  from (0.65, 0.35, -0.15) to (0.55, -0.45, -0.40) m along a minimum-jerk line (Eq. 5.16) lifted
  by 8 cm mid-way (an approach from above), the gripper (tool0's z) pointing down while it turns
  60 deg about the vertical to line up with the part, tilting up to 5 deg mid-way as a hand
  does. Position DMP (Eq. 5.7) and quaternion DMP (Ude et al. 2014) share the phase, open loop
  with phase stopping (Eq. 5.8, alpha_c = 100 1/m^2): when the arm lags the target, both slow.
  The goal comes on /goal; its orientation is the demonstration's last. A sphere (R = 8 cm)
  sits on the demonstrated path at its midpoint (0.60, -0.05, -0.195) m: the position DMP
  steers around it (coupling term Eq. 4.14, lambda = 1 m^2), and the pick_down stack (safety
  bounds / collision avoidance of tool0 and the links / gripper within 10 deg of down /
  orientation / position / posture) keeps the orientation while it does.
frame: >
  base_link coordinates, m; the UR10 stands on its 1.2 m pedestal, so z < 0 is free space
  below the base. The CSV was generated with s = t / 6, m = 10 s^3 - 15 s^4 + 6 s^5,
  p = p0 + m (g - p0) + (0, 0, 0.08 sin(pi m)), q = Rz(60 deg m) Rx(5 deg sin(pi m)) q_down,
  q_down = (1, 0, 0, 0) (x, y, z, w).
duration: 9.0
# tool0 at (0.65, 0.35, -0.15) m, gripper down (UR10 pose inverse kinematics).
initial_q: [0.27, -0.6584, 2.0179, -2.9303, -1.5708, -1.3008]
stack: pick_down
mode: tracking
dmp:
  demo: csv
  demo_path: config/demos/pick_approach.csv
  orientation: true
  fit: forcing
  formulation: modified
  tau: 6.0
  n_basis: 60
  alpha_c: 100.0
  coupling: dynamic_potential
  potential_strength: 1.0
  closed_loop: false
sim:
  mode: servo
goals:
  - {t: 0.5, position: [0.55, -0.45, -0.40]}
obstacles:
  - name: sphere_on_path
    appear: 0.0
    center: [0.60, -0.05, -0.195]
    radius: 0.08
expect:
  contacts: 0
  goal_error: 0.01
  orientation_error_deg: 2.0
  cone_half_angle_deg: 10.0

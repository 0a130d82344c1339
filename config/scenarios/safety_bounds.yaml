# Thesis §6.2, Fig. 6.6: goal attractor across an obstacle with reduced joint limits, so that the
# velocity plateaus and the acceleration slopes of the safety level show in the joint velocities.
name: safety_bounds
description: >
  Attract tool0 from (0.5, 0.5, -0.5) m to (-0.5, 0.5, 0.5) m with the package's default stack
  (Table 4.4 with link and self-collision avoidance, table_4_4_smooth) in attractor mode
  (Fig. 4.30) around a sphere of radius 0.15 m at (0.0, 0.55, 0.0), between start
  and goal. The joint velocity bounds are cut to 15 % of the UR10's (0.31 rad/s shoulders,
  0.47 rad/s elbow and wrists) and the acceleration bound to 1 rad/s^2: the solver saturates
  them, and the plot shows the plateaus and slopes.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 14.0
# tool0 at the thesis start (0.5, 0.5, -0.5) m (UR10Model.inverse_position from the arc start).
initial_q: [0.5539, -0.1407, 1.5553, -2.0419, -1.589, 0.0]
# The safety level under test is the same in every stack. Table 4.4 as printed (table_4_4) has no
# self-collision level: under these reduced bounds its forearm swings into wrist 2 (732 contact
# samples), so the experiment runs on the default stack, which keeps them apart.
stack: table_4_4_smooth
mode: attractor
parameters:
  controller:
    velocity_scale: 0.15
    acceleration_limit: 1.0
sim:
  mode: servo
goals:
  - {t: 0.2, position: [-0.5, 0.5, 0.5]}
obstacles:
  - name: sphere_between
    appear: 0.0
    center: [0.0, 0.55, 0.0]
    radius: 0.15
expect:
  contacts: 0
  goal_error: 0.01
  # The bounds bind: some joint reaches at least this fraction of its reduced velocity limit.
  velocity_saturation: 0.95

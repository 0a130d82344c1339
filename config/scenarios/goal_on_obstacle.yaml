# Thesis §6.1, Fig. 6.4: goal attractor with a sphere on the goal. The arm stops at the sphere's
# surface and keeps trying to get closer; the velocity bounds hold on the way.
name: goal_on_obstacle
description: >
  Attract tool0 from (0.5, 0.5, -0.5) m to the goal (-0.5, 0.5, 0.5) m with the stack safety
  bounds / collision avoidance of tool0 and the links (Eqs. 3.11-3.12) / goal attractor
  (Eqs. 4.2-4.5, config/stacks/goal_attractor.yaml). A sphere of radius 0.15 m (the thesis gives
  none) is centred on the goal: the goal is unreachable and the arm must stop at the surface
  (plus the 2 cm safety distance) without touching it.
frame: >
  Thesis coordinates are the UR10 base frame and are used unchanged as base_link coordinates
  (x, y, z in m; the identity map). The simulated UR10 stands on a 1.2 m pedestal, so the points
  with z < 0 that the thesis uses (start z = -0.47 or -0.5) are free space below the base.
duration: 8.0
# tool0 at the thesis start (0.5, 0.5, -0.5) m (UR10Model.inverse_position from the arc start).
initial_q: [0.5539, -0.1407, 1.5553, -2.0419, -1.589, 0.0]
stack: goal_attractor
mode: attractor
sim:
  mode: servo
goals:
  - {t: 0.2, position: [-0.5, 0.5, 0.5]}
obstacles:
  - name: sphere_on_goal
    appear: 0.0
    center: [-0.5, 0.5, 0.5]
    radius: 0.15
expect:
  contacts: 0
  # The thesis expects the stack to stop at the obstacle: tool0 ends this far from the goal (m),
  # outside the sphere but at most the wrist's size (which meets the sphere first) beyond it,
  # with the arm's clearance (m) within the safety distance plus a few cm at the end.
  stop_distance: [0.15, 0.25]
  final_clearance: [0.0, 0.05]

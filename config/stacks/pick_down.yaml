# A pick approach with the gripper pointing down (beyond the thesis, issue 18). Levels:
#   safety bounds (Eqs. 3.5-3.7)
#   / collision avoidance of tool0 and the links, pedestal and floor (Eqs. 3.11-3.12, braking)
#   / orientation cone: tool0's z axis (the flange normal, the gripper's approach axis) within
#     10 deg of straight down, an inequality damped as Eq. 3.11
#     (hqp_controller/tasks/orientation.py)
#   / orientation tracking of /dmp/target's rotation (or the orientation held)
#   / position tracking (Eq. 3.4)
#   / posture (joint wind-up).
# Protected: tool0 and every link segment against every obstacle, the pedestal and the floor,
# the joint limits, and the gripper's direction: the cone is a hard bound below collision
# avoidance only, so a target outside it is followed up to its edge. The orientation ranks above
# the position: where an avoidance row binds, the position gives way and the orientation is
# kept. No field level: steer around obstacles in the DMP (coupling, Eq. 5.18), as
# config/scenarios/pick_approach.yaml does; the avoidance rows alone stop the tool at an
# obstacle in front of its target (Fig. 3.13). Unprotected: a position target the arm cannot
# reach with the gripper down is tracked only as closely as the remaining degrees of freedom
# allow.
name: pick_down
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.15}
      - {type: environment_avoidance, safety_distance: 0.02, activation: 0.15,
         exclude: robot}
  - name: orientation_limit
    tasks:
      - {type: orientation_cone, axis: [0.0, 0.0, 1.0], direction: [0.0, 0.0, -1.0],
         half_angle: 10.0, activation: 5.0}
  - name: orientation
    tasks:
      - {type: orientation, gain: 10.0}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0}
  - name: posture
    tasks:
      - {type: posture, gain: 1.0, q_rest: default, tolerance: 3.1416}

# Full tool pose (beyond the thesis, issue 18): table_4_4_smooth with the tracking level made a
# 6-D pose task, tool0's position (Eq. 3.4) and its orientation (J_w qd = w_t + K/2 log(R_t R^T),
# hqp_controller/tasks/orientation.py) in one equality level. The orientation comes from
# /dmp/target's rotation (a DMP with an orientation DMP), else the orientation the tool had when
# its reference lost one is held.
#
# Protected: tool0 and every link segment against every obstacle (Eqs. 3.11-3.12, braking
# bound), the pedestal and floor, the joint limits (Eqs. 3.5-3.7); the wrists no longer swing
# freely while the position is held (the orientation rows fix them). Position and orientation
# share one level: while the stream or an avoidance row takes degrees of freedom, both errors
# grow together (a least-squares compromise, 1 m of position weighed as 1 rad). Use pick_down
# when the orientation must win. Unprotected: the tool's direction has no hard bound.
name: pose_tracking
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
  - name: obstacle_avoidance
    tasks:
      - {type: field, kind: stream, gain: 0.1, danger_distance: 0.3, max_speed: 0.5,
         goal: movement, onset: 0.5}
  - name: tracking
    tasks:
      - {type: pose, tracking_gain: 10.0, orientation_gain: 10.0}
  - name: posture
    tasks:
      - {type: posture, gain: 1.0, q_rest: default, tolerance: 3.1416}

# Table 4.4 with the acceleration bounds of Fig. 4.30: safety bounds / collision avoidance of
# tool0 and the link segments (Eqs. 3.11-3.12) / the adaptive stream (Eqs. 4.21-4.24) as an
# equality task / trajectory tracking or goal attraction.
# Protected: tool0 and every link segment, with the thesis's rows as printed (braking: false).
# Unprotected: self-collision (no self_avoidance task); fast closing speeds (the rows may ask for
# more deceleration than Eq. 3.7 allows, and they ignore the latency: docs/latency_budget.md),
# joint wind-up (no posture level); under a tracked DMP its stream never switches on (its goal is
# the tracked target, just ahead of tool0).
# Thesis-only: the default is table_4_4_smooth. (With the braking bound, the planar concave trap
# of test_controller.py stops with two links at their margins instead of escaping as Fig. 4.27.)
name: table_4_4
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.1, braking: false}
      # The pedestal and the floor of config/environment.yaml. Links whose mesh never comes near a
      # shape though their capsule would (the UR10's upper arm and the pedestal) have no row
      # for it: the robot description's environment_excluded (exclude: robot).
      # As printed like the obstacle rows above (braking: false): the pedestal's braking rows
      # beside the thesis's obstacle rows make the level infeasible near an obstacle on the goal,
      # and its least-squares violation then lets tool0 into the sphere (test_controller.py).
      - {type: environment_avoidance, safety_distance: 0.02, activation: 0.1, braking: false,
         exclude: robot}
  - name: obstacle_avoidance
    tasks:
      - {type: field, kind: stream, gain: 0.05, danger_distance: 0.1, max_speed: 0.5}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

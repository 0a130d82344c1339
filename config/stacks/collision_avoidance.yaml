# Section 6.3.1: safety bounds / collision avoidance (Eq. 3.11 for tool0, Eq. 3.12 for the link
# segments) / trajectory tracking (Eq. 3.4). The solver returns the least-norm
# solution among the optima, which is the damping a last posture level would add.
# Protected: tool0 and every link segment (with the braking bound of docs/latency_budget.md).
# Unprotected: joint wind-up (no posture level); stuck in front of concave obstacles
# (Fig. 3.13). Thesis-only: the default is table_4_4_smooth.
name: collision_avoidance
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds, position: true, velocity: true, acceleration: true}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.1}
      # The pedestal and the floor of config/environment.yaml. Links whose mesh never comes near a
      # shape though their capsule would (the UR10's upper arm and the pedestal) have no row
      # for it: the robot description's environment_excluded (exclude: robot).
      - {type: environment_avoidance, safety_distance: 0.02, activation: 0.1,
         exclude: robot}
      # Non-adjacent links kept 1 cm apart on their collision hulls (hqp_controller/
      # self_avoidance.py): the forearm and the wrists otherwise fold into each other.
      - {type: self_avoidance, safety_distance: 0.01, activation: 0.1}
  - name: tracking
    tasks:
      - {type: reference, mode: auto, tracking_gain: 10.0, attractor_gain: 1.0,
         attractor_shape: combined, attractor_radius: 0.3}

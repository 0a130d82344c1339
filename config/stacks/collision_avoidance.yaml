# Section 6.3.1: safety bounds / collision avoidance (Eq. 3.11 for tool0, Eq. 3.12 for the link
# segments) / trajectory tracking (Eq. 3.4), with a damping level for a unique solution.
name: collision_avoidance
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds, position: true, velocity: true, acceleration: true}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.15}
  - name: tracking
    tasks:
      - {type: reference, mode: auto, tracking_gain: 10.0, attractor_gain: 1.0,
         attractor_shape: combined, attractor_radius: 0.3}
  - name: posture
    tasks:
      - {type: posture, gain: 0.0}

# Goal attractor (Section 6.1, Fig. 3.13): safety bounds / collision avoidance / attraction to the
# goal with the combined paraboloidal-conical field (Eqs. 4.2-4.5). With concave obstacles this
# stack gets stuck: the lexicographic order never trades avoidance for attraction.
# Protected: tool0 and every link segment (with the braking bound of docs/latency_budget.md).
# Unprotected: joint wind-up (no posture level). Thesis-only: the default is table_4_4_smooth.
name: goal_attractor
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: true, segments: true, safety_distance: 0.02,
         activation: 0.1}
      # Non-adjacent links kept 1 cm apart on their collision hulls (hqp_controller/
      # self_avoidance.py): the forearm and the wrists otherwise fold into each other.
      - {type: self_avoidance, safety_distance: 0.01, activation: 0.1}
  - name: attractor
    tasks:
      - {type: reference, mode: attractor, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

# Table 4.3: safety bounds (with the acceleration bounds of Sec. 4.4 against oscillations) /
# an obstacle avoidance field as an equality task (here Panagou's vortex, Eqs. 4.9-4.11; kind may
# be repulsive, vortex, dynamic or log_barrier), blended with the attraction to the reference as in
# Eq. 4.11 / trajectory tracking.
# Unprotected: tool0 and every link have no hard avoidance row (the field is an equality
# task below the safety bounds, and it acts on tool0 only), and joint wind-up. Issue 13 measured
# contacts in 18 of 24 random scenes with it (commit 675d4f9). Thesis-only: the default is
# table_4_4_smooth.
name: table_4_3
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: obstacle_avoidance
    tasks:
      - {type: field, kind: vortex, speed: 0.2, influence: 0.15, safety: 0.03,
         attraction_gain: 1.0, attraction_radius: 0.3}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

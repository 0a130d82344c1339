# A plain stack: safety bounds (Eqs. 3.5-3.7) / trajectory tracking (Eq. 3.4). Obstacle avoidance
# is left to the trajectory generator, as in Section 6.3.2 (the DMP of Eq. 5.18 with the term of
# Eq. 4.14), or there is no obstacle (Section 6.1, Table 6.1's arc).
# Unprotected: every obstacle, tool0 and links alike (no avoidance level), and joint wind-up.
# Thesis-only; use it without obstacles, or with a DMP that steers tool0 (then the links are
# still unprotected).
name: bounds_tracking
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

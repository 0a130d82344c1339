# Section 3.2.3: safety bounds / workspace limitation of tool0 (Eq. 3.9) above the tracking task,
# so tool0 stops at the border of the box when the path leaves it (Fig. 3.4). The box is the
# half-space z <= 0 of base_link (the table top of a UR10 on a pedestal), bounded far away in the
# other directions.
# Unprotected: every obstacle, tool0 and links alike (no avoidance level), and joint wind-up.
# Thesis-only (Fig. 3.4).
name: workspace_box
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: workspace
    tasks:
      - {type: workspace, p_min: [-2.0, -2.0, -2.0], p_max: [2.0, 2.0, 0.0]}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

# Safety bounds / collision avoidance of the link segments only (Eq. 3.12, Algorithm 2; tool0 has
# no row of its own) / trajectory tracking. For Section 6.3.2, where the DMP (Eq. 5.18 with the
# term of Eq. 4.14) steers tool0 around the obstacle: the DMP knows tool0's path only, so the
# arm's links, which sweep through the sphere of Section 6.3 with a plain stack, are kept out
# by the controller.
# Protected: the link segments (tool0 only as the end of the wrist_3 capsule, no row of its
# own). Unprotected: joint wind-up (no posture level). Thesis-only: the default is
# table_4_4_smooth.
name: link_avoidance
levels:
  - name: safety_bounds
    tasks:
      - {type: safety_bounds}
  - name: collision_avoidance
    tasks:
      - {type: collision_avoidance, tool: false, segments: true, safety_distance: 0.02,
         activation: 0.15}
      # The pedestal and the floor of config/environment.yaml. Links whose mesh never comes near a
      # shape though their capsule would (the UR10's upper arm and the pedestal) have no row
      # for it: the robot description's environment_excluded (exclude: robot).
      - {type: environment_avoidance, safety_distance: 0.02, activation: 0.15,
         exclude: robot}
      # Non-adjacent links kept 1 cm apart on their collision hulls (hqp_controller/
      # self_avoidance.py): the forearm and the wrists otherwise fold into each other.
      - {type: self_avoidance, safety_distance: 0.01, activation: 0.15}
  - name: tracking
    tasks:
      - {type: reference, tracking_gain: 10.0, attractor_gain: 1.0, attractor_shape: combined,
         attractor_radius: 0.3}

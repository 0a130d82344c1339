# hqp-dmp sweep: worst scene 5 (sweep_47_0389, unavoidable, goal free): min clearance -26.8 cm, goal error 0.0 cm, 265 contact steps.
# Rerun: hqp-dmp run /tmp/campaign47/worst_5.yaml
name: sweep_47_0389
description: 'hqp-dmp sweep scene 389 of seed 47: attractor, 6 obstacle(s), 5 moving'
duration: 18.0
initial_q: [1.067084, 0.295051, 0.868734, -1.247384, 2.740153, -0.567236]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.35221, -0.34008, 0.74259]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.8405, -0.4103, 0.3339]
  radius: 0.1138
  velocity: [-0.181, 0.0813, -0.024]
- name: obstacle_1
  appear: 0.0
  center: [0.896, 0.7686, 0.936]
  radius: 0.2604
  velocity: [-0.2102, -0.126, -0.2018]
- name: obstacle_2
  appear: 0.0
  center: [-0.1718, 0.0219, -0.7761]
  radius: 0.2478
  velocity: [0.0834, 0.1546, 0.1626]
- name: obstacle_3
  appear: 0.0
  center: [-0.0477, -0.3094, 0.4411]
  semi_axes: [0.074, 0.135, 0.3236]
  orientation: [0.107515, -0.493618, 0.16875, 0.846348]
- name: obstacle_4
  appear: 0.0
  center: [-0.5198, 0.8448, -0.0225]
  semi_axes: [0.331, 0.2411, 0.0769]
  orientation: [-0.205155, -0.707962, -0.646735, -0.196047]
  velocity: [0.1742, -0.1303, -0.018]
- name: obstacle_5
  appear: 0.0
  center: [-0.5343, 0.8533, -0.4188]
  semi_axes: [0.1144, 0.1915, 0.1346]
  orientation: [-0.186419, -0.668556, -0.012282, 0.719813]
  velocity: [0.3672, -0.196, 0.0241]
expect:
  sweep:
    seed: 47
    index: 389
    goal_q: [-2.721537, 0.127199, -1.815347, -1.350433, 1.538953, 2.739078]
    goal_inside: false

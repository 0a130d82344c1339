# hqp-dmp sweep: worst scene 2 (sweep_0_0057, unavoidable, goal free): min clearance -23.4 cm, goal error 106.2 cm, 393 contact steps.
# Rerun: hqp-dmp run bench/results/sweep_worst/worst_2.yaml
name: sweep_0_0057
description: 'hqp-dmp sweep scene 57 of seed 0: attractor, 6 obstacle(s), 4 moving'
duration: 12.0
initial_q: [2.754489, -3.025104, -1.698594, -1.802594, -1.967163, 2.452892]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.21278, 0.11971, 1.14804]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [-0.2161, -0.6201, -0.2871]
  semi_axes: [0.077, 0.2953, 0.3096]
  orientation: [-0.307758, -0.804929, -0.341397, 0.375264]
  velocity: [0.3187, 0.1999, 0.0899]
- name: obstacle_1
  appear: 0.0
  center: [0.0907, -0.0736, 0.4624]
  semi_axes: [0.2792, 0.1194, 0.1427]
  orientation: [0.176193, -0.10528, -0.977064, 0.056726]
- name: obstacle_2
  appear: 0.0
  center: [0.0815, -0.016, 0.5104]
  semi_axes: [0.1566, 0.1765, 0.2185]
  orientation: [0.440018, -0.022929, 0.058725, -0.895773]
- name: obstacle_3
  appear: 0.0
  center: [2.0659, 0.4861, 1.5939]
  radius: 0.3063
  velocity: [-0.3692, -0.0856, -0.1471]
- name: obstacle_4
  appear: 0.0
  center: [1.7736, -0.2987, 1.1436]
  semi_axes: [0.26, 0.1743, 0.3124]
  orientation: [0.162562, 0.812593, -0.457163, 0.322907]
  velocity: [-0.3803, 0.0707, -0.1982]
- name: obstacle_5
  appear: 0.0
  center: [-0.4068, 2.1058, -0.3859]
  semi_axes: [0.3471, 0.3051, 0.2636]
  orientation: [-0.061055, -0.829533, -0.373821, -0.410372]
  velocity: [0.1004, -0.4525, 0.1798]
expect:
  sweep:
    seed: 0
    index: 57
    goal_q: [1.400147, -1.116845, -0.61765, 3.023661, 0.771831, 0.908197]
    goal_inside: false

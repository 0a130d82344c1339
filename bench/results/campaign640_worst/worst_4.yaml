# hqp-dmp sweep: worst scene 4 (sweep_29_0545, unavoidable, goal free): min clearance -27.7 cm, goal error 65.6 cm, 166 contact steps.
# Rerun: hqp-dmp run /tmp/campaign640/worst_4.yaml
name: sweep_29_0545
description: 'hqp-dmp sweep scene 545 of seed 29: attractor, 5 obstacle(s), 5 moving'
duration: 12.0
initial_q: [1.430574, -1.97027, 1.45447, -2.350505, 1.010164, 1.286155]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.05465, -0.57277, 0.47856]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.0756, -0.3333, 1.3111]
  semi_axes: [0.2368, 0.34, 0.1058]
  orientation: [0.136383, -0.954423, 0.252698, -0.081364]
  velocity: [-0.1135, 0.188, -0.2675]
- name: obstacle_1
  appear: 0.0
  center: [-1.7486, -0.8114, 0.7447]
  radius: 0.1981
  velocity: [0.4346, 0.0902, -0.0301]
- name: obstacle_2
  appear: 0.0
  center: [-1.3991, -0.7809, 0.9938]
  radius: 0.292
  velocity: [0.3827, 0.1418, -0.1077]
- name: obstacle_3
  appear: 0.0
  center: [0.1095, 0.602, -0.5984]
  semi_axes: [0.2947, 0.2468, 0.1708]
  orientation: [-0.319711, 0.858516, 0.269038, -0.297244]
  velocity: [-0.0444, -0.2665, 0.3379]
- name: obstacle_4
  appear: 0.0
  center: [0.145, -1.0326, 1.448]
  radius: 0.174
  velocity: [-0.0839, 0.1857, -0.2585]
expect:
  sweep:
    seed: 29
    index: 545
    goal_q: [-1.994754, 0.440748, -2.264433, 0.502183, 1.331361, 1.434763]
    goal_inside: false

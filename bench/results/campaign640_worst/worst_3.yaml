# hqp-dmp sweep: worst scene 3 (sweep_29_0290, unavoidable, goal free): min clearance -30.8 cm, goal error 0.0 cm, 180 contact steps.
# Rerun: hqp-dmp run /tmp/campaign640/worst_3.yaml
name: sweep_29_0290
description: 'hqp-dmp sweep scene 290 of seed 29: attractor, 6 obstacle(s), 3 moving'
duration: 12.0
initial_q: [-1.273098, -0.922491, -0.594374, -2.497476, -0.516115, -2.584068]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.40923, 0.2562, 0.18115]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.5589, 0.1646, 0.7496]
  semi_axes: [0.1052, 0.0653, 0.2516]
  orientation: [0.144201, -0.696129, 0.149471, -0.687218]
  velocity: [-0.2026, -0.1408, 0.0705]
- name: obstacle_1
  appear: 0.0
  center: [0.1351, 0.0576, 0.9524]
  radius: 0.133
- name: obstacle_2
  appear: 0.0
  center: [0.0056, -0.139, 0.9152]
  radius: 0.0969
- name: obstacle_3
  appear: 0.0
  center: [0.0277, 0.0708, 1.1339]
  radius: 0.172
- name: obstacle_4
  appear: 0.0
  center: [0.8043, -1.1167, -0.9361]
  radius: 0.2598
  velocity: [-0.1925, 0.2578, 0.2463]
- name: obstacle_5
  appear: 0.0
  center: [-0.3278, 0.1986, 1.1173]
  radius: 0.1655
  velocity: [0.0976, -0.0401, -0.0834]
expect:
  sweep:
    seed: 29
    index: 290
    goal_q: [-0.285279, -1.613635, -2.502146, -0.580876, 1.939945, -2.680173]
    goal_inside: false

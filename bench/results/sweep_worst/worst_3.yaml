# hqp-dmp sweep: worst scene 3 (sweep_0_0016, unavoidable, goal free): min clearance -20.1 cm, goal error 20.6 cm, 440 contact steps.
# Rerun: hqp-dmp run bench/results/sweep_worst/worst_3.yaml
name: sweep_0_0016
description: 'hqp-dmp sweep scene 16 of seed 0: attractor, 4 obstacle(s), 4 moving'
duration: 12.0
initial_q: [2.677136, -1.962333, -1.972529, -2.860078, 2.542225, -3.09181]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.46076, -0.1309, -0.07226]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.1554, 1.3597, -0.5733]
  semi_axes: [0.0833, 0.0948, 0.0998]
  orientation: [-0.545627, 0.01667, 0.211887, 0.810628]
  velocity: [-0.131, -0.408, 0.1474]
- name: obstacle_1
  appear: 0.0
  center: [0.0861, 0.5191, -0.014]
  radius: 0.2314
  velocity: [-0.0557, -0.2846, -0.0106]
- name: obstacle_2
  appear: 0.0
  center: [-0.1764, -0.5387, -0.1297]
  radius: 0.1751
  velocity: [0.0168, 0.1569, 0.0501]
- name: obstacle_3
  appear: 0.0
  center: [-0.0488, 0.7598, -0.2734]
  radius: 0.279
  velocity: [-0.0758, -0.2497, 0.0765]
expect:
  sweep:
    seed: 0
    index: 16
    goal_q: [3.036966, -0.79002, 2.117054, -0.988826, -1.414344, -1.950312]
    goal_inside: false

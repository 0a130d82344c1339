# hqp-dmp sweep: worst scene 5 (sweep_0_0093, avoidable, goal free): min clearance -16.1 cm, goal error 4.1 cm, 235 contact steps.
# Rerun: hqp-dmp run bench/results/sweep_worst/worst_5.yaml
name: sweep_0_0093
description: 'hqp-dmp sweep scene 93 of seed 0: attractor, 5 obstacle(s), 5 moving'
duration: 12.0
initial_q: [1.691691, -1.770745, -2.741319, -1.166108, -2.558752, -2.506178]
mode: attractor
sim: {mode: servo}
goals:
- t: 0.2
  position: [0.04723, 0.25856, 1.33131]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.0229, 0.7348, 0.2498]
  radius: 0.2287
  velocity: [-0.008, -0.3039, 0.151]
- name: obstacle_1
  appear: 0.0
  center: [-0.5918, 1.2636, 0.6117]
  semi_axes: [0.1858, 0.3313, 0.0721]
  orientation: [-0.10465, 0.578053, 0.658979, 0.469734]
  velocity: [0.1223, -0.2368, 0.1081]
- name: obstacle_2
  appear: 0.0
  center: [0.4702, -0.8867, 1.3572]
  semi_axes: [0.2461, 0.1223, 0.2938]
  orientation: [-0.314255, 0.832915, 0.455517, -0.000414]
  velocity: [-0.1094, 0.247, -0.1141]
- name: obstacle_3
  appear: 0.0
  center: [1.3153, -1.7103, 2.0461]
  semi_axes: [0.3245, 0.3247, 0.1796]
  orientation: [0.211419, -0.707711, -0.332077, 0.586663]
  velocity: [-0.239, 0.3646, -0.1626]
- name: obstacle_4
  appear: 0.0
  center: [0.282, -0.3107, 0.7095]
  radius: 0.0876
  velocity: [-0.1115, 0.1049, -0.0436]
expect:
  sweep:
    seed: 0
    index: 93
    goal_q: [-0.736709, -1.416962, -0.715146, 0.099527, 0.872179, -0.448597]
    goal_inside: false

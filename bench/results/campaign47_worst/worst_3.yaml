# hqp-dmp sweep: worst scene 3 (sweep_47_0171, unavoidable, goal free): min clearance -29.1 cm, goal error 3.2 cm, 226 contact steps.
# Rerun: hqp-dmp run /tmp/campaign47/worst_3.yaml
name: sweep_47_0171
description: 'hqp-dmp sweep scene 171 of seed 47: tracking, 6 obstacle(s), 5 moving'
duration: 18.0
initial_q: [3.098797, -0.096901, -1.518661, -1.025464, 0.537083, 2.139835]
mode: tracking
dmp: {demo: minimum_jerk, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.26423, 0.05657, -0.39872]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [0.125, 1.0766, 0.3518]
  radius: 0.1051
  velocity: [-0.1222, -0.2708, -0.0907]
- name: obstacle_1
  appear: 0.0
  center: [-0.5458, -0.1798, -0.2523]
  radius: 0.264
- name: obstacle_2
  appear: 0.0
  center: [-0.7679, 0.6263, 0.5305]
  radius: 0.1933
  velocity: [0.1211, -0.3009, -0.0319]
- name: obstacle_3
  appear: 0.0
  center: [-1.446, 1.4611, -0.1506]
  radius: 0.1461
  velocity: [0.2359, -0.2996, -0.0008]
- name: obstacle_4
  appear: 0.0
  center: [-0.6892, 0.5498, 0.7272]
  semi_axes: [0.1047, 0.163, 0.104]
  orientation: [0.061057, -0.048072, -0.144754, -0.986411]
  velocity: [0.0672, -0.4393, -0.0759]
- name: obstacle_5
  appear: 0.0
  center: [0.8587, 0.1752, 0.4216]
  semi_axes: [0.3181, 0.2301, 0.288]
  orientation: [0.018504, 0.86624, 0.422443, 0.266136]
  velocity: [-0.3293, -0.0569, -0.1004]
expect:
  sweep:
    seed: 47
    index: 171
    goal_q: [1.86229, 0.221335, 2.013225, -0.640646, -0.659095, -1.572601]
    goal_inside: false

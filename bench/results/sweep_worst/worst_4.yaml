# hqp-dmp sweep: worst scene 4 (sweep_0_0030, unavoidable, goal free): min clearance -19.3 cm, goal error 0.0 cm, 740 contact steps.
# Rerun: hqp-dmp run bench/results/sweep_worst/worst_4.yaml
name: sweep_0_0030
description: 'hqp-dmp sweep scene 30 of seed 0: tracking, 5 obstacle(s), 4 moving'
duration: 12.0
initial_q: [0.729183, -3.063024, 2.698692, -2.465503, 1.598666, 1.739987]
mode: tracking
dmp: {demo: minimum_jerk, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [0.26151, 0.3849, 0.35837]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [-0.7518, 1.6658, 0.7212]
  radius: 0.1416
  velocity: [0.1836, -0.2729, -0.0641]
- name: obstacle_1
  appear: 0.0
  center: [-0.2933, 0.5722, 0.8899]
  radius: 0.2822
  velocity: [0.1173, -0.2596, -0.2279]
- name: obstacle_2
  appear: 0.0
  center: [0.0281, 0.2483, 0.3968]
  radius: 0.0503
- name: obstacle_3
  appear: 0.0
  center: [0.4365, -0.2814, 0.9892]
  radius: 0.1232
  velocity: [-0.2701, 0.2397, -0.261]
- name: obstacle_4
  appear: 0.0
  center: [-1.4326, 2.0523, -0.8088]
  radius: 0.0541
  velocity: [0.3055, -0.3048, 0.2216]
expect:
  sweep:
    seed: 0
    index: 30
    goal_q: [0.393927, -1.888036, 2.511235, -1.931343, 0.15412, -2.012559]
    goal_inside: false

# hqp-dmp sweep: worst scene 1 (sweep_0_0021, unavoidable, goal free): min clearance -28.3 cm, goal error 123.3 cm, 184 contact steps.
# Rerun: hqp-dmp run bench/results/sweep_worst/worst_1.yaml
name: sweep_0_0021
description: 'hqp-dmp sweep scene 21 of seed 0: tracking, 6 obstacle(s), 4 moving'
duration: 12.0
initial_q: [-1.393398, -0.864321, 2.678967, -0.887351, 0.81078, 0.967027]
mode: tracking
dmp: {demo: ellipsoid_arc, tau: 6.0}
sim: {mode: servo}
goals:
- t: 0.2
  position: [-0.30378, 0.42762, 0.2557]
obstacles:
- name: obstacle_0
  appear: 0.0
  center: [-0.1062, 0.2134, 0.201]
  radius: 0.0562
- name: obstacle_1
  appear: 0.0
  center: [-0.6913, -0.0856, 0.1122]
  radius: 0.1267
  velocity: [0.0957, 0.0841, 0.0126]
- name: obstacle_2
  appear: 0.0
  center: [-0.1468, 0.4494, 0.1785]
  radius: 0.07
- name: obstacle_3
  appear: 0.0
  center: [0.5382, 1.0477, -0.6279]
  radius: 0.271
  velocity: [-0.1832, -0.3322, 0.2723]
- name: obstacle_4
  appear: 0.0
  center: [0.4447, 0.5755, 0.8823]
  radius: 0.1146
  velocity: [-0.1061, -0.0292, -0.1249]
- name: obstacle_5
  appear: 0.0
  center: [0.4708, 0.1452, 0.3683]
  radius: 0.1154
  velocity: [-0.1701, -0.0652, -0.1684]
expect:
  sweep:
    seed: 0
    index: 21
    goal_q: [1.758144, -1.603477, 2.270973, -0.448981, 0.933215, 1.454221]
    goal_inside: false
